"""
``ros2 run [--prefix PREFIX] <package> <executable> [args ...]``.

Resolution follows ros2run and ros2pkg exactly: the package's prefix comes from the ament
index (``ament_index_python.get_package_prefix`` over AMENT_PREFIX_PATH); its executables are
the files below ``<prefix>/lib/<package>/`` (walked recursively, sorted, directories starting
with '.' skipped) that the user may execute; the one whose file name equals the executable
name is run. Error texts are ros2run's: "Package 'X' not found", "No executable found",
"Multiple executables found:".

Unlike ros2run, which runs the program as a child and waits for it, the shim replaces its own
process with the program (``exec``). The program keeps the pid that was started, so SIGINT and
SIGTERM sent to that pid (or to its process group) reach the program itself, and its exit
status is the exit status of ``ros2 run``.
"""

import argparse
import os
import shlex
import signal
import sys
from typing import Optional

from astop_ros2_shim.cli import ArgumentParser, Result
from astop_sim.trials.executables import (get_executable_path, MultipleExecutables,
                                          PackageNotFound)


def exec_executable(*, path: str, argv: list[str], prefix: Optional[list[str]] = None) -> str:
    """
    Replace this process with ``[*prefix, path, *argv]``; return only on failure.

    Signal dispositions that Python changes at start-up (SIGPIPE, SIGXFSZ ignored) are reset
    to their defaults first, as ``subprocess`` does for its children.

    :param path: the executable
    :param argv: its arguments, passed through unchanged (including ``--ros-args ...``)
    :param prefix: a command to put before the executable (resolved on PATH), or None
    :returns: the error message when the program could not be executed
    """
    cmd = (prefix or []) + [path] + argv
    for name in ('SIGPIPE', 'SIGXFSZ'):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execvp(cmd[0], cmd)
    except OSError as error:
        return f"Failed to execute '{cmd[0]}': {error.strerror}"
    raise AssertionError('unreachable')  # pragma: no cover


def add_arguments(parser: ArgumentParser) -> None:
    """
    Add ros2run's arguments.

    :param parser: the ``ros2 run`` parser
    """
    parser.add_argument(
        '--prefix',
        help='Prefix command, which should go before the executable. Command must be wrapped '
             "in quotes if it contains spaces (e.g. --prefix 'gdb -ex run --args').")
    parser.add_argument('package_name', help='Name of the ROS package')
    parser.add_argument('executable_name', help='Name of the executable')
    parser.add_argument(
        'argv', nargs=argparse.REMAINDER, help='Pass arbitrary arguments to the executable')


def main(*, parser: ArgumentParser, args: argparse.Namespace) -> Result:
    """
    Resolve and execute the executable; return only on failure.

    :param parser: the ``ros2 run`` parser
    :param args: the parsed arguments
    :returns: the error message (exit code 1)
    """
    try:
        path = get_executable_path(
            package_name=args.package_name, executable_name=args.executable_name)
    except (PackageNotFound, MultipleExecutables) as error:
        return str(error)  # ros2run's texts
    if path is None:
        return (f"No executable found: no executable file '{args.executable_name}' in "
                f"package '{args.package_name}'")
    prefix = shlex.split(args.prefix) if args.prefix is not None else None
    if prefix == []:
        prefix = None
    return exec_executable(path=path, argv=args.argv, prefix=prefix)
