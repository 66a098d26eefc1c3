"""
ProcessGroup leaves no orphan, however its owner ends (plain processes, no ROS graph).

An owner process starts a group: a plain sleeper, one that ignores SIGINT and SIGTERM and
starts a grandchild in a session of its own, and one that re-executes itself (as the ROS
wheels' bootstrap does). The owner is then stopped by each signal; afterwards no process
carrying the group's marker may be left.
"""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

from astop_sim.trials.processes import interrupt_on_signals, Interrupted, ProcessGroup
from astop_sim.trials.watchdog import marked
import pytest

OWNER = textwrap.dedent("""
    import os, sys, time
    from astop_sim.trials.processes import Interrupted, interrupt_on_signals, ProcessGroup
    log_dir, grace = sys.argv[1], float(sys.argv[2])
    py = [sys.executable, '-I', '-S', '-c']
    stubborn = ('import signal, subprocess, sys, time\\n'
                'signal.signal(signal.SIGINT, signal.SIG_IGN)\\n'
                'signal.signal(signal.SIGTERM, signal.SIG_IGN)\\n'
                'subprocess.Popen([sys.executable, "-I", "-S", "-c", "import time; '
                'time.sleep(600)"], start_new_session=True)\\n'
                'print("grandchild started", flush=True)\\n'
                'time.sleep(600)\\n')
    reexec = ('import os, sys; os.execv(sys.executable, [sys.executable, "-I", "-S", "-c", '
              '"import time; time.sleep(600)"])')
    with interrupt_on_signals():
        try:
            with ProcessGroup(log_dir, grace=grace) as group:
                group.start('plain', py + ['import time; time.sleep(600)'])
                group.start('stubborn', py + [stubborn])
                group.start('reexec', py + [reexec])
                while 'grandchild started' not in group.log('stubborn'):
                    time.sleep(0.05)
                print(group.marker, ' '.join(str(p.pid) for p in group.procs.values()),
                      flush=True)
                while True:
                    time.sleep(1)
        except Interrupted as exc:
            sys.exit(128 + exc.signum)
""")


@pytest.fixture
def owners():
    """Yield a list of (owner, marker); at the end every owner and marked process is killed."""
    started = []
    yield started
    for owner, marker in started:
        if owner.poll() is None:
            owner.kill()
            owner.wait()
        for pid in marked(marker):
            os.kill(pid, signal.SIGKILL)


def _start_owner(tmp_path: pathlib.Path, grace: float,
                 started: list) -> tuple[subprocess.Popen, str, list]:
    script = tmp_path / 'owner.py'
    script.write_text(OWNER)
    owner = subprocess.Popen([sys.executable, str(script), str(tmp_path / 'logs'), str(grace)],
                             stdout=subprocess.PIPE, text=True, start_new_session=True)
    line = owner.stdout.readline().split()
    assert line, f'the owner did not start its group (exit code {owner.poll()})'
    started.append((owner, line[0]))
    return owner, line[0], [int(p) for p in line[1:]]


def _wait_gone(marker: str, timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while marked(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    return marked(marker)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=['SIGINT', 'SIGTERM', 'SIGHUP'])
def test_a_stop_signal_stops_the_tree_and_the_owner_exits_128_plus_n(tmp_path, sig, owners):
    owner, marker, _ = _start_owner(tmp_path, 1.0, owners)
    assert len(marked(marker)) == 4  # three children and the grandchild
    owner.send_signal(sig)
    assert owner.wait(timeout=30) == 128 + sig
    assert _wait_gone(marker, 5.0) == []


def test_sigkill_of_the_owner_leaves_nothing_even_a_stopped_child(tmp_path, owners):
    owner, marker, (plain, _, _) = _start_owner(tmp_path, 1.0, owners)
    os.kill(plain, signal.SIGSTOP)  # cannot act on its death signal until continued
    owner.kill()
    owner.wait(timeout=10)
    assert _wait_gone(marker, 15.0) == []


def test_the_death_signal_survives_an_exec_and_acts_before_the_watchdog(tmp_path, owners):
    owner, marker, (plain, _, reexec) = _start_owner(tmp_path, 60.0, owners)
    owner.kill()
    owner.wait(timeout=10)
    deadline = time.monotonic() + 10.0  # well before the watchdog's 60 s
    while {plain, reexec} & set(marked(marker)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not {plain, reexec} & set(marked(marker)), 'SIGTERM from the kernel did not come'


def test_a_second_signal_while_stopping_does_not_cut_the_stop_short(tmp_path):
    group = ProcessGroup(tmp_path / 'logs', grace=0.5)
    group.start('stubborn', [sys.executable, '-I', '-S', '-c',
                             'import signal, time\n'
                             'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                             'print("ready", flush=True)\n'
                             'time.sleep(600)'])
    while 'ready' not in group.log('stubborn'):
        time.sleep(0.05)

    def interrupt(signum, frame):  # 0.2 s into the stop, while it waits for SIGINT to act
        os.kill(os.getpid(), signal.SIGINT)

    old = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 0.2)
    try:
        with interrupt_on_signals(), pytest.raises(Interrupted, match='SIGINT'):
            group.stop_all()
    finally:
        signal.signal(signal.SIGALRM, old)
    assert group.procs['stubborn'].poll() is not None
    assert marked(group.marker) == []
