"""
The cross-play runner killed each way leaves no process behind, and a finished bag.

The runner (``ros2 run astop_sim crossplay``, recording) is signalled mid-trial with SIGINT,
SIGTERM, SIGHUP or SIGKILL. Every process of the session carries the test's process-group
marker in its environment (the runner passes its environment on), so a scan of
/proc/*/environ finds any survivor, whichever process group or session it is in.
"""

import os
import signal
import time

from astop_sim.bag.info import bag_info
from astop_sim.processes import executable, wait_for
from astop_sim.watchdog import marked
import pytest

pytestmark = pytest.mark.integration

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGKILL]


@pytest.mark.parametrize('sig', SIGNALS, ids=[s.name for s in SIGNALS])
def test_the_runner_killed_each_way_leaves_no_survivor(session, tmp_path, sig):
    group, out = session.group, tmp_path / 'out'
    runner = group.start('crossplay', [
        executable('astop_sim', 'crossplay'), '--graph', 'fig3', '--trials', '1', '--rtf', '2',
        '--domain-id', str(session.domain_id), '--out', str(out), '--record', 'session'])
    referee_log = out / 'fig3' / 'logs' / 'referee.log'
    try:
        wait_for(lambda: referee_log.exists() and 'trial 0: announced' in referee_log.read_text(),
                 120, 'the first trial')
    except Exception as exc:  # noqa: BLE001 - re-raised with the runner's log
        raise AssertionError(f'{exc}\n{group.log("crossplay")[-3000:]}') from None
    started = set(marked(group.marker)) - {runner.pid}
    assert len(started) >= 6, started  # world, cf0, cf1, recorder, referee, watchdog
    os.kill(runner.pid, sig)
    code = group.wait('crossplay', 60)
    assert code == (-sig if sig == signal.SIGKILL else 128 + sig), group.log('crossplay')
    deadline = time.monotonic() + 30.0
    while marked(group.marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = {pid: open(f'/proc/{pid}/cmdline', 'rb').read().replace(b'\0', b' ')[:200]
            for pid in marked(group.marker)}
    assert not left, f'survivors: {left}'
    if sig != signal.SIGKILL:
        assert (f'crossplay: interrupted by {sig.name}; every started process was stopped'
                in group.log('crossplay'))
    # The recorder was stopped by a signal it handles (the runner's, or the kernel's SIGTERM
    # when the runner died): its bag was finished.
    bag = out / 'fig3' / 'bags' / 'session'
    assert (bag / 'metadata.yaml').is_file(), (out / 'fig3' / 'logs' / 'recorder.log'
                                               ).read_text()[-2000:]
    assert {t.name for t in bag_info(bag).topics} >= {'/clock', '/poses', '/trial'}
