"""
Output files and folders: never overwritten, never written through a symlink.

A results file is appended to only by the session that wrote it. A run writes into a new
folder (:func:`new_output_dir`): one the user names must be new or empty.

Every output file of a session (its results, logs, schedule, fleet files) is created with
``O_CREAT | O_EXCL | O_NOFOLLOW``: an existing file, or a symlink planted where it goes, is an
error instead of being overwritten or written through. A results file (JSON lines, each row
with the ``session_id`` of the session that wrote it) is opened with ``O_APPEND |
O_NOFOLLOW`` when it exists and every row in it is of the same session.
"""

from __future__ import annotations

import datetime
import itertools
import json
import os
import pathlib
import stat
from typing import IO

from astop_policy.core.errors import AstopError

_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, 'O_CLOEXEC', 0)
_APPEND = os.O_RDWR | os.O_APPEND | os.O_NOFOLLOW | getattr(os, 'O_CLOEXEC', 0)
#: Largest results file read to check its session, bytes.
MAX_RESULTS_BYTES = 256 * 2**20


def _why(exc: OSError) -> str:
    if exc.errno == 40:  # ELOOP: O_NOFOLLOW met a symlink
        return 'it is a symlink, which is never followed'
    if exc.errno == 17:  # EEXIST
        return 'it exists, and an output file is never overwritten'
    return exc.strerror or str(exc)


def create_new(path: str | os.PathLike[str], binary: bool = False,
               error: type[AstopError] = AstopError) -> IO:
    """
    Create and open a new file for writing; it must not exist (not even as a symlink).

    :param binary: open it in binary mode (else UTF-8 text).
    :raises error: naming the file when it exists, is a symlink or cannot be created.
    """
    target = os.fspath(path)
    try:
        fd = os.open(target, _CREATE, 0o644)
    except OSError as exc:
        raise error(f'{target}: cannot create it ({_why(exc)})') from None
    return os.fdopen(fd, 'wb') if binary else os.fdopen(fd, 'w', encoding='utf-8')


def write_new(path: str | os.PathLike[str], text: str,
              error: type[AstopError] = AstopError) -> None:
    """Write ``text`` to a new file (:func:`create_new`)."""
    with create_new(path, error=error) as f:
        f.write(text)


def open_results(path: str | os.PathLike[str], session_id: str,
                 error: type[AstopError] = AstopError) -> IO:
    """
    Open a JSON-lines results file for appending rows of session ``session_id``.

    A new file is created. An existing one is appended to only when it is a regular file
    (not a symlink) whose every row names this session (a non-empty ``session_id``).

    :raises error: naming the file otherwise.
    """
    target = os.fspath(path)
    try:
        return create_new(target, error=error)
    except error:
        if os.path.islink(target):
            raise error(f'{target}: cannot open it (it is a symlink, which is never followed)'
                        ) from None
        if not os.path.lexists(target):
            raise
    try:
        fd = os.open(target, _APPEND)
    except OSError as exc:
        raise error(f'{target}: cannot open it ({_why(exc)})') from None
    f = os.fdopen(fd, 'r+', encoding='utf-8', errors='replace')
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_RESULTS_BYTES:
            raise error(f'{target}: exists and is not a results file of this session')
        rows = 0
        for line in f:
            try:
                row = json.loads(line)
            except ValueError:
                row = None
            if not session_id or not isinstance(row, dict) or row.get(
                    'session_id') != session_id:
                raise error(f'{target}: exists and holds rows that are not results of this '
                            f"session ({session_id or 'none'}); a results file is appended to "
                            'only by its own session')
            rows += 1
        if not rows:
            raise error(f'{target}: exists and holds no results of this session')
    except BaseException:
        f.close()
        raise
    return f


def new_output_dir(out: str, default_root: str, error: type[AstopError] = AstopError
                   ) -> pathlib.Path:
    """
    Create the output folder of one run and return it; a folder that holds anything is refused.

    :param out: the folder; '' for a new ``<default_root>/<YYYY_MM_DD-HH_MM_SS>`` (``_2``,
        ``_3`` ... appended when that exists), as ``ros2 bag record`` names its bags.
    :param default_root: where the new folders of ``out=''`` go, e.g. ``'out/crossplay'``.
    :raises error: when ``out`` exists and is not an empty directory.
    """
    if not out:
        stamp = datetime.datetime.now().strftime('%Y_%m_%d-%H_%M_%S')
        for n in itertools.count(1):
            path = pathlib.Path(default_root) / (stamp if n == 1 else f'{stamp}_{n}')
            try:
                path.mkdir(parents=True)
            except FileExistsError:
                continue
            return path
    path = pathlib.Path(out)
    if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
        return path
    if path.exists() or path.is_symlink():
        raise error(f'{path}: exists and is not an empty folder; a run never writes into an '
                    'existing output folder (give a new --out, or none for a new '
                    f'{default_root}/<date>-<time>)')
    path.mkdir(parents=True)
    return path
