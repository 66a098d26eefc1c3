"""
Stop what a :class:`~astop_sim.trials.processes.ProcessGroup` started once its owner is gone.

Run by the group as ``python -I -S watchdog.py MARKER GRACE`` (standard library only, no
site-packages, so no ROS bootstrap re-exec; it starts in a few milliseconds). Its standard
input is the read end of a pipe whose only writer is the owner (which may write lines
``grace S`` to make it wait longer for a slow process): it reads until end of file,
which happens when the owner closes the pipe after stopping its processes, or when the owner
dies in any way, SIGKILL included. Then it looks for every live process whose environment
holds ``MARKER`` (the group sets it for each process it starts, and those pass it on to what
they start), sends each SIGCONT (a stopped process cannot act on the death signal it got),
waits up to ``GRACE`` seconds for them to exit on their own (each direct child got SIGTERM
from the kernel when the owner died, PR_SET_PDEATHSIG), and SIGKILLs the rest. It runs in a
session of its own, so a signal to the owner's process group does not reach it.
"""

import os
import signal
import sys
import time


def marked(marker: str) -> list[int]:
    """
    Return the pids of live processes whose environment has the variable ``marker``.

    Zombies (exited, not yet reaped) have an empty environment and are not listed.

    :param marker: environment variable name.
    """
    key = marker.encode() + b'='
    me = os.getpid()
    found = []
    for name in os.listdir('/proc'):
        if not name.isdigit() or int(name) == me:
            continue
        try:
            with open(f'/proc/{name}/environ', 'rb') as f:
                env = f.read()
        except OSError:  # gone, or not ours
            continue
        if env.startswith(key) or b'\0' + key in env:
            found.append(int(name))
    return found


def _send(pids: list, sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except OSError:  # gone meanwhile
            pass


def reap(marker: str, grace: float) -> int:
    """
    Wait up to ``grace`` s for the marked processes to exit, then SIGKILL the rest.

    :returns: how many had to be killed.
    """
    pids = marked(marker)
    _send(pids, signal.SIGCONT)
    deadline = time.monotonic() + grace
    while pids and time.monotonic() < deadline:
        time.sleep(0.1)
        pids = marked(marker)
    _send(pids, signal.SIGKILL)
    return len(pids)


def main(argv: list) -> int:
    """Wait for the owner to go, then clean up after it."""
    if len(argv) != 3:
        print('usage: watchdog.py MARKER GRACE', file=sys.stderr)
        return 2
    marker, grace = argv[1], float(argv[2])
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    for line in sys.stdin.buffer:  # 'grace S' raises the wait for a slower process
        words = line.split()
        if len(words) == 2 and words[0] == b'grace':
            grace = max(grace, float(words[1]))
    reap(marker, grace)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
