"""The cross-play runner's schedule and command line (no processes started)."""

from astop_policy.core.errors import ConfigError
from astop_sim.crossplay import arrangements, CrossplayConfig, main, make_schedule, table
import numpy as np
import pytest


def test_arrangements_are_the_distinct_seat_orders():
    assert arrangements(('SP', 'SP', 'ASTOP')) == [('ASTOP', 'SP', 'SP'), ('SP', 'ASTOP', 'SP'),
                                                   ('SP', 'SP', 'ASTOP')]


def test_schedule_seats_different_seeds_and_cycles_arrangements(repo_root):
    config = CrossplayConfig(graphs=('fig5',), trials=6, policies=str(repo_root / 'policies'))
    schedule, files = make_schedule('fig5', config, ['cf0', 'cf1', 'cf2'],
                                    np.random.default_rng(0))
    assert len(schedule) == 4 * 6
    for entry in schedule:
        seeds = [int(pid.rsplit('-s', 1)[1]) for pid in entry['policy_ids']]
        assert len(set(seeds)) == 3
        for pid, algorithm in zip(entry['policy_ids'], entry['arrangement']):
            assert pid.startswith(f'fig5-{algorithm.lower()}-')
    mixed = [e['arrangement'] for e in schedule if e['pairing'] == ['SP', 'SP', 'ASTOP']]
    assert len({tuple(a) for a in mixed}) == 3
    assert all(f.name.startswith('fig5-') for seat in files for f in seat)


def test_missing_policies_are_reported(tmp_path):
    config = CrossplayConfig(graphs=('fig3',), trials=1, policies=str(tmp_path))
    with pytest.raises(ConfigError, match='need policies of at least 2 seeds, found 0'):
        make_schedule('fig3', config, ['cf0', 'cf1'], np.random.default_rng(0))


def test_zero_trials_is_refused(capsys):
    assert main(['--trials', '0']) == 2
    assert 'crossplay: error: trials must be in 1..100000, got 0' in capsys.readouterr().err


def test_table_reports_normalised_sim_and_game_rewards():
    rows = [{'drones': ['cf0', 'cf1'], 'pairing': ['SP', 'SP'], 'normalized_reward': r,
             'game_reward_of_decisions': r, 'collision_count': c}
            for r, c in ((1.0, 0), (0.0, 1))]
    text = table('fig3', rows, 2)
    assert 'normalised' in text and '(SP, SP)' in text and '0.500 +- 0.500' in text
