"""
Load for stress and soak runs: CPU hogs, random SIGSTOP/SIGCONT pauses, RSS samples.

A stress run (``crossplay --stress``, ``bench soak``) plays its trials on a machine made as
busy as CI's: :data:`HOG_CODE` processes spin on every core, and a :class:`Pauser` stops a
random node of the session now and then (SIGSTOP), for a random wall time, then lets it go on
(SIGCONT), as a loaded scheduler or a swapping machine would. Trials during which a paused
node fell behind must come out *invalid*, never wrongly scored; the others must score what
their bag says (:mod:`astop_sim.bag.check`).

:func:`rss_kib` reads a process's resident set size from ``/proc`` (Linux), for the soak's
memory-growth figures.
"""

from __future__ import annotations

import signal
import sys
import threading
from typing import Callable, Sequence

import numpy as np

#: The hog: one process spinning a core, at normal priority (nothing else to do).
HOG_CODE = 'while True:\n    pass\n'


def hog_argv() -> list[str]:
    """Return the command line of one CPU hog process."""
    return [sys.executable, '-I', '-S', '-c', HOG_CODE]


def rss_kib(pid: int) -> int | None:
    """Return the resident set size of process ``pid``, KiB (None: gone, or not Linux)."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii', errors='replace') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


class Pauser:
    """
    Pause random processes of a session now and then: SIGSTOP, a random wait, SIGCONT.

    It runs in its own thread from :meth:`start` to :meth:`stop`; a paused process is always
    continued, on every exit path (:meth:`stop` continues the one paused at the time).

    :param send: ``send(name, sig)`` signals the process (group) ``name``.
    :param names: the processes it may pause.
    :param rng: draws which process, how long (uniform up to ``longest``) and when (the gap
        before each pause is uniform up to ``2 * longest``, at least 0.2 s).
    :param longest: longest pause, wall s.
    """

    def __init__(self, send: Callable[[str, int], None], names: Sequence[str],
                 rng: np.random.Generator, longest: float) -> None:
        self.send = send
        self.names = list(names)
        self.rng = rng
        self.longest = float(longest)
        self.pauses: list[tuple[str, float]] = []
        """Each pause made: (process, wall s)."""
        self._stop = threading.Event()
        self._paused: str | None = None
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name='pauser', daemon=True)

    def start(self) -> 'Pauser':
        """Start pausing; return self."""
        if self.names and self.longest > 0:
            self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(max(0.2, float(self.rng.uniform(0, 2 * self.longest)))):
            name = self.names[int(self.rng.integers(len(self.names)))]
            wait = float(self.rng.uniform(0.05, self.longest))
            with self._lock:
                if self._stop.is_set():
                    return
                self.send(name, signal.SIGSTOP)
                self._paused = name
            self._stop.wait(wait)
            with self._lock:
                self.send(name, signal.SIGCONT)
                self._paused = None
            self.pauses.append((name, wait))

    def stop(self) -> None:
        """Stop pausing, and continue the process paused now (if any)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=self.longest + 5.0)
        with self._lock:
            if self._paused is not None:
                self.send(self._paused, signal.SIGCONT)
                self._paused = None

    def summary(self) -> str:
        """Return one line: how many pauses, of which processes, how long in all."""
        if not self.pauses:
            return 'no pauses'
        per: dict[str, int] = {}
        for name, _ in self.pauses:
            per[name] = per.get(name, 0) + 1
        total = sum(w for _, w in self.pauses)
        return (f'{len(self.pauses)} SIGSTOP/SIGCONT pauses ({total:.1f} s of wall time in all, '
                f'longest {max(w for _, w in self.pauses):.2f} s): '
                + ', '.join(f'{n} {c}x' for n, c in sorted(per.items())))
