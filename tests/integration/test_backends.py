"""The runner against a Crazyswarm2 server it did not start (--backend crazyswarm2)."""

import json

from astop_sim.trials.processes import executable
import pytest

pytestmark = pytest.mark.integration


def _crossplay(session, out, *args):
    session.group.start('crossplay', [
        executable('astop_sim', 'crossplay'), '--graph', 'fig3', '--trials', '1',
        '--domain-id', str(session.domain_id), '--out', str(out), *args])
    return session.group.wait('crossplay', 240)


def test_crossplay_flies_on_a_running_crazyswarm2_server(session, tmp_path):
    # The PyBullet world started by hand plays "a running Crazyswarm2 server": the runner only
    # finds it on the domain, checks its robots against the graph, and starts drones and
    # referee; the drones fly home between trials, as on Crazyswarm2's simulator or hardware.
    session.world('fig3', rtf=10.0)
    out = tmp_path / 'xp'
    code = _crossplay(session, out, '--backend', 'crazyswarm2')
    log = session.group.log('crossplay')
    assert code == 0, f'crossplay exited with {code}:\n{log[-3000:]}\n{session.logs()}'
    assert 'on the running Crazyswarm2 server, full_state commands, poses from tf' in log
    rows = [json.loads(line) for line in (out / 'fig3' / 'results.jsonl').read_text()
            .splitlines()]
    assert len(rows) == 3
    for row in rows:
        assert row['outcomes'] == ['reached'] * 2 or row['collision_count'] > 0, row
    for drone in ('cf0', 'cf1'):
        drone_log = (out / 'fig3' / 'logs' / f'{drone}.log').read_text()
        # The referee announced trials 1 and 2 only once both drones were back on their
        # start nodes (a drone may take the next trial before it logs its land plan's end).
        assert drone_log.count('flying home') >= 2, drone_log
    assert not (out / 'fig3' / 'logs' / 'world.log').exists()


def test_crossplay_refuses_a_server_whose_robots_are_off_the_graph(session, tmp_path):
    session.world('fig5', rtf=10.0)
    code = _crossplay(session, tmp_path / 'xp', '--backend', 'crazyswarm2')
    log = session.group.log('crossplay')
    assert code == 2, log
    assert ('crossplay: error: robot cf0: initial_position (2, 4, 0) m is on no start node of '
            "graph 'fig3'") in log
    assert 'Traceback' not in log
