"""
Exceptions raised at the public boundaries of the learning core, and command-line glue.

Every message names the file, field or item at fault and what is wrong, so a command line
can print it as one line instead of a traceback.
"""

import argparse
import errno
import math
import sys
from typing import Callable, NoReturn

#: Longest error message a command prints, characters (user data is quoted bounded already;
#: this also bounds messages that carry a log tail).
MAX_MESSAGE_CHARS = 4000
#: Errors of a path the user gave: bad input (exit code 2); other OS errors give 1.
_PATH_ERRNOS = {errno.ENOENT, errno.EEXIST, errno.ENOTDIR, errno.EISDIR, errno.EACCES,
                errno.EPERM, errno.ENAMETOOLONG, errno.EROFS, errno.ELOOP}


class AstopError(Exception):
    """Base class of the package's errors."""


class GraphError(AstopError):
    """A graph file or graph description is invalid."""


class GameError(AstopError):
    """A game (payoff table, symmetries, joint actions) is invalid."""


class PolicyFileError(AstopError):
    """A policy file is unreadable, corrupt, of a foreign schema, or for another graph."""


class ConfigError(AstopError):
    """An experiment or training configuration value is out of range."""


class ArgumentParser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line on stderr with exit code 2."""

    def error(self, message: str) -> NoReturn:
        """
        Print ``PROG: error: MESSAGE`` and a pointer to ``--help``; exit 2.

        :param message: what is wrong with the command line
        """
        self.exit(2, f"{self.prog}: error: {bounded(message, 500)} (see '{self.prog} --help')\n")


def run_command(prog: str, call: Callable[[], int], interrupted: str = 'interrupted') -> int:
    """
    Run a command-line body: bad input is one line on stderr and exit code 2.

    :param prog: the command's name, first on the error line.
    :param call: the body; returns the exit code.
    :param interrupted: what to say on Ctrl-C (exit code 130).
    :returns: the exit code; an OSError on a path (missing, not a directory, permission...)
        is bad input too (one line, 2); other OSErrors give one line and 1.
    """
    try:
        return call()
    except AstopError as exc:
        print(f'{prog}: error: {bounded(str(exc))}', file=sys.stderr)
        return 2
    except OSError as exc:
        where = f'{bounded(str(exc.filename), 200)}: ' if exc.filename is not None else ''
        print(f'{prog}: error: {where}{exc.strerror or exc}', file=sys.stderr)
        return 2 if exc.errno in _PATH_ERRNOS else 1
    except KeyboardInterrupt:
        print(f'{prog}: {interrupted}', file=sys.stderr)
        return 130


def bounded(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """Return ``text`` cut to ``limit`` characters, saying how much was cut."""
    if len(text) <= limit:
        return text
    return f'{text[:limit]}... ({len(text) - limit} more characters)'


def int_arg(low: int = -2**63, high: int = 2**63 - 1) -> Callable[[str], int]:
    """
    Return an argparse type: an integer in ``low..high`` (default: any signed 64-bit).

    argparse turns its error into one usage line and exit code 2.
    """
    if high < 2**63 - 1:
        wanted = f'an integer in {low}..{high}'
    else:
        wanted = 'a 64-bit integer' if low == -2**63 else f'a 64-bit integer >= {low}'

    def parse(text: str) -> int:
        digits = text.strip().lstrip('+-')
        value = int(text) if digits.isdigit() and len(digits) <= 19 else None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f'must be {wanted}, got {bounded(repr(text), 40)}')
        return value
    return parse


def float_arg(text: str) -> float:
    """Parse a finite float for argparse (nan and inf refused)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be a finite number, got {bounded(repr(text), 40)}')
    return value
