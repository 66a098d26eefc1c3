"""
Start and always stop the processes of a session (runner and integration tests).

Each process runs in its own session (process group) with its output in a log file, so that
stopping it also stops anything it re-executed or spawned. :class:`ProcessGroup` is a context
manager: leaving it, normally or by an exception, stops every process it started (SIGINT,
then SIGTERM, then SIGKILL, each after a bounded wait).

Nothing outlives the owner (the process that made the group), however it ends:

* Leaving the group by an exception, :class:`Interrupted` included (SIGINT, SIGTERM or SIGHUP
  under :func:`interrupt_on_signals`), stops everything in order. A second signal while it
  stops is held until the stop is done, so it cannot cut the stop short.
* If the owner is killed (SIGKILL, a crash), each process gets SIGTERM from the kernel at
  once (Linux ``PR_SET_PDEATHSIG``, set between fork and exec; an exec keeps it, so the ROS
  wheels' bootstrap re-exec and ``ros2 run``'s exec do too), which the stack's nodes handle
  as a clean shutdown (the recorder finishes its bag). And a watchdog
  (:mod:`astop_sim.trials.watchdog`, its own session, started with the first process)
  notices the owner is gone, waits up to the longest ``grace`` of the processes, and
  SIGKILLs whatever is left that carries the group's environment marker
  (:attr:`ProcessGroup.marker`): grandchildren, and processes that were stopped (SIGSTOP) or
  hung.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pathlib
import secrets
import signal
import subprocess
import sys
import threading
import time
from typing import Iterator, Mapping, Sequence

from astop_policy.core.errors import AstopError

#: Prefix of the environment variable that marks the processes of one group (and what they
#: start): ``ASTOP_PROCESS_GROUP_<token>=1``.
MARKER_PREFIX = 'ASTOP_PROCESS_GROUP_'
#: Signals that stop a session in order: Ctrl-C, ``kill``/``timeout``/CI cancel, hang-up.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_PR_SET_PDEATHSIG = 1
try:
    _LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith('linux') else None
except OSError:  # pragma: no cover - no C library to load
    _LIBC = None


class Interrupted(KeyboardInterrupt):
    """
    A stop signal (SIGINT, SIGTERM or SIGHUP) arrived; raised by :func:`interrupt_on_signals`.

    It is a KeyboardInterrupt, so code that stops on Ctrl-C stops on all three.

    :param signum: the signal number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def interrupt_on_signals(signals: Sequence[int] = STOP_SIGNALS) -> Iterator[None]:
    """
    Raise :class:`Interrupted` in the main thread on each of ``signals``; restore on leaving.

    Outside the main thread (where Python cannot set handlers) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def _signals_held() -> Iterator[list[int]]:
    """Hold stop signals (main thread): they are noted in the yielded list, not acted on."""
    held: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    old = {s: signal.signal(s, lambda signum, frame: held.append(signum))
           for s in STOP_SIGNALS}
    try:
        yield held
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _child_setup(parent: int) -> None:
    """In the child between fork and exec: SIGTERM when the parent dies (Linux)."""
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the death signal was armed
        os._exit(1)


def executable(package: str, name: str) -> str:
    """
    Path of a package's executable, resolved through the ament index as ``ros2 run`` does.

    :raises AstopError: when the package or the executable is not installed.
    """
    from astop_sim.trials.executables import (get_executable_path, MultipleExecutables,
                                              PackageNotFound)

    try:
        path = get_executable_path(package_name=package, executable_name=name)
    except (PackageNotFound, MultipleExecutables) as exc:
        raise AstopError(f'{package} {name}: {exc}') from None
    if path is None:
        raise AstopError(f"no executable '{name}' in package '{package}' (is the workspace "
                         'built and sourced?)')
    return path


def ros_args(params: Mapping[str, object], remaps: Mapping[str, str] | None = None) -> list[str]:
    """``--ros-args -p name:=value ... -r from:=to`` for a command line."""
    out = ['--ros-args']
    for key, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + ']'
        elif isinstance(value, str):
            text = "'" + value.replace("'", "''") + "'"
        else:
            text = str(value)
        out += ['-p', f'{key}:={text}']
    for src, dst in (remaps or {}).items():
        out += ['-r', f'{src}:={dst}']
    return out


def dds_profile() -> str | None:
    """Return the path of the stack's Fast DDS profile (config/fastdds.xml), if installed."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = pathlib.Path(get_package_share_directory('astop_sim')) / 'config' / 'fastdds.xml'
    except (ImportError, LookupError, ValueError):
        return None
    return str(path) if path.exists() else None


class ProcessGroup:
    """
    Processes started for one session, all stopped on exit, even if the owner is killed.

    Start processes from the main thread (or a thread that outlives the group): the kernel's
    death signal follows the thread that started a process, not the whole owner process.

    :param log_dir: directory of the per-process log files.
    :param env: environment of the processes (default: this process's). Unless it sets
        FASTRTPS_DEFAULT_PROFILES_FILE, the processes get the stack's Fast DDS profile
        (:func:`dds_profile`: fast reliable repairs under load).
    :param grace: default wait of :meth:`stop` before it escalates a signal, and how long
        the watchdog lets the processes exit on their own once the owner is gone, before it
        SIGKILLs them, s.
    """

    def __init__(self, log_dir: str | os.PathLike[str],
                 env: Mapping[str, str] | None = None, grace: float = 5.0) -> None:
        self.log_dir = pathlib.Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        profile = dds_profile()
        if profile and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in self.env:
            self.env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
        #: Environment variable set (to '1') for every process of this group.
        self.marker = MARKER_PREFIX + secrets.token_hex(8)
        self.watchdog_env = dict(self.env)
        self.env[self.marker] = '1'
        self.grace = grace
        self.procs: dict[str, subprocess.Popen] = {}
        self.graces: dict[str, float] = {}
        self._logs: dict[str, object] = {}
        self._watchdog: subprocess.Popen | None = None
        self._watchdog_pipe: int | None = None

    def _start_watchdog(self) -> None:
        read, write = os.pipe()  # neither end is inherited by the processes started later
        try:
            self._watchdog = subprocess.Popen(
                [sys.executable, '-I', '-S', str(pathlib.Path(__file__).with_name('watchdog.py')),
                 self.marker, repr(self.grace)], stdin=read, stdout=subprocess.DEVNULL,
                env=self.watchdog_env, start_new_session=True)
        except BaseException:
            os.close(write)
            raise
        finally:
            os.close(read)
        self._watchdog_pipe = write

    def _stop_watchdog(self) -> None:
        if self._watchdog_pipe is not None:
            os.close(self._watchdog_pipe)
            self._watchdog_pipe = None
        if self._watchdog is not None:
            try:  # it finds nothing left and exits at once
                self._watchdog.wait(timeout=max([self.grace, *self.graces.values()]) + 5.0)
            except subprocess.TimeoutExpired:
                self._watchdog.kill()
                self._watchdog.wait()
            self._watchdog = None

    def start(self, name: str, argv: Sequence[str],
              grace: float | None = None) -> subprocess.Popen:
        """
        Start ``argv`` as process ``name``; its output goes to ``<log_dir>/<name>.log``.

        :param grace: how long it may take to stop, s (default: the group's), e.g. a recorder
            finishing its bag.
        """
        if self._watchdog is None:
            self._start_watchdog()
        if grace is not None:
            self.graces[name] = grace
            if grace > self.grace:  # the watchdog waits for the slowest
                os.write(self._watchdog_pipe, f'grace {grace!r}\n'.encode())
        log = open(self.log_dir / f'{name}.log', 'wb')
        self._logs[name] = log
        parent = os.getpid()
        proc = subprocess.Popen(list(argv), stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                start_new_session=True, preexec_fn=lambda: _child_setup(parent))
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        """Return the log text of process ``name`` so far."""
        path = self.log_dir / f'{name}.log'
        return path.read_text(errors='replace') if path.exists() else ''

    def wait(self, name: str, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for ``name`` to exit; its exit code, or None if running."""
        try:
            return self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def signal(self, name: str, sig: int) -> None:
        """Send ``sig`` to the process group of ``name`` (if it still runs)."""
        proc = self.procs[name]
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, name: str, grace: float | None = None) -> int | None:
        """
        Stop one process: SIGINT, then SIGTERM, then SIGKILL, each after ``grace`` s.

        Each signal is followed by SIGCONT, so that a stopped (SIGSTOP) process acts on it.

        :param grace: wait per signal, s (default: the one it was started with, else the
            group's).
        """
        grace = self.graces.get(name, self.grace) if grace is None else grace
        proc = self.procs[name]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            self.signal(name, sig)
            self.signal(name, signal.SIGCONT)
            try:
                proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                continue
        code = proc.poll()
        try:  # reap anything left in its group
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return code

    def stop_all(self, grace: float | None = None, reraise: bool = True) -> None:
        """
        Stop every process, in reverse start order, close the logs, end the watchdog.

        Stop signals that arrive meanwhile are held until everything is stopped, then
        delivered (unless ``reraise`` is false: the caller is stopping because of one).
        """
        with _signals_held() as held:
            for name in reversed(list(self.procs)):
                self.stop(name, grace)
            for log in self._logs.values():
                log.close()
            self._stop_watchdog()
        if held and reraise:
            signal.raise_signal(held[0])

    def __enter__(self) -> 'ProcessGroup':
        """Return self."""
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        """Stop everything."""
        self.stop_all(reraise=exc_type is None)


def wait_for(predicate, timeout: float, what: str, interval: float = 0.1) -> None:  # noqa: ANN001
    """
    Poll ``predicate`` until true or ``timeout`` s pass.

    :raises AstopError: saying what was waited for, when it times out.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    raise AstopError(f'timed out after {timeout:g} s waiting for {what}')
