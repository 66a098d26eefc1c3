"""
The stress helpers (``astop_sim.trials.stress``) on real processes: pauses, hogs, RSS.

The pauser signals real child processes (sleepers), so a stop that left one stopped would
show as a process in state T.
"""

import os
import signal
import subprocess
import sys
import time

from astop_sim.trials.stress import hog_argv, Pauser, rss_kib
import numpy as np
import pytest


def _state(pid):
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        return f.read().rsplit(')', 1)[1].split()[0]


@pytest.fixture
def sleepers():
    procs = {name: subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
             for name in ('a', 'b')}
    yield procs
    for proc in procs.values():
        proc.kill()
        proc.wait()


def test_pauses_stop_and_continue_the_named_processes(sleepers):
    sent = []

    def send(name, sig):
        sent.append((name, sig))
        os.kill(sleepers[name].pid, sig)

    pauser = Pauser(send, list(sleepers), np.random.default_rng(1), longest=0.1).start()
    time.sleep(1.5)
    pauser.stop()
    assert len(pauser.pauses) >= 2
    assert all(name in sleepers and 0.05 <= wait <= 0.1 for name, wait in pauser.pauses)
    # Every SIGSTOP is followed by the SIGCONT of the same process.
    stops = [n for n, s in sent if s == signal.SIGSTOP]
    conts = [n for n, s in sent if s == signal.SIGCONT]
    assert stops == conts
    assert all(_state(p.pid) != 'T' for p in sleepers.values())


def test_stop_continues_the_process_paused_at_the_time(sleepers):
    paused = []

    def send(name, sig):
        os.kill(sleepers[name].pid, sig)
        if sig == signal.SIGSTOP:
            paused.append(name)

    # Seed 34 draws a first gap of 0.24 s and a pause of 26 s: stop() comes in the pause.
    pauser = Pauser(send, ['a'], np.random.default_rng(34), longest=30.0).start()
    deadline = time.monotonic() + 10.0
    while not paused and time.monotonic() < deadline:
        time.sleep(0.05)
    assert paused and _state(sleepers['a'].pid) == 'T'
    pauser.stop()
    assert _state(sleepers['a'].pid) != 'T'


def test_no_pauses_when_the_longest_is_zero(sleepers):
    pauser = Pauser(lambda name, sig: pytest.fail('signalled'), ['a'],
                    np.random.default_rng(0), longest=0.0).start()
    time.sleep(0.3)
    pauser.stop()
    assert pauser.pauses == [] and pauser.summary() == 'no pauses'


def test_summary_counts_pauses_per_process():
    pauser = Pauser(lambda name, sig: None, ['a', 'b'], np.random.default_rng(0), 1.0)
    pauser.pauses = [('a', 0.5), ('b', 0.25), ('a', 1.0)]
    assert pauser.summary() == ('3 SIGSTOP/SIGCONT pauses (1.8 s of wall time in all, longest '
                                '1.00 s): a 2x, b 1x')


def test_a_hog_spins_a_core():
    hog = subprocess.Popen(hog_argv())
    try:
        start = time.process_time()
        time.sleep(1.0)
        with open(f'/proc/{hog.pid}/stat', encoding='ascii') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
        assert cpu > 0.3  # of one second of wall time, on a machine with other work
        assert time.process_time() - start < 0.3  # this process did not do the spinning
    finally:
        hog.kill()
        hog.wait()


def test_rss_of_this_process_and_of_a_gone_one():
    assert rss_kib(os.getpid()) > 1000
    proc = subprocess.Popen([sys.executable, '-c', 'pass'])
    proc.wait()
    assert rss_kib(proc.pid) is None
