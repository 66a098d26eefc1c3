"""The seeded random-graph generator of Table 1."""

from astop_policy.core.errors import ConfigError
from astop_policy.core.randgraph import graph_rng, random_game
import numpy as np
import pytest


def test_same_seed_same_graph():
    a = random_game(3, 7, graph_rng(0, 3, 7, 5)).graph
    b = random_game(3, 7, graph_rng(0, 3, 7, 5)).graph
    assert a.fingerprint == b.fingerprint


def test_different_index_different_graph():
    a = random_game(3, 7, graph_rng(0, 3, 7, 5)).graph
    b = random_game(3, 7, graph_rng(0, 3, 7, 6)).graph
    assert a.fingerprint != b.fingerprint


@pytest.mark.parametrize('cell', [(2, 5), (3, 9), (5, 11)])
def test_graphs_have_the_requested_size_and_positive_best(cell):
    n, m = cell
    game = random_game(n, m, graph_rng(1, n, m, 0))
    assert game.n_players == n and game.n_actions == (m,) * n
    assert game.max_reward > 0


def test_many_graphs_have_symmetries():
    with_symmetry = sum(bool(random_game(3, 7, graph_rng(2, 3, 7, i)).interchangeable_classes())
                        for i in range(60))
    assert 20 <= with_symmetry <= 59


def test_twins_are_exact_symmetries():
    for i in range(20):
        game = random_game(4, 9, graph_rng(3, 4, 9, i))
        for cls in game.interchangeable_classes():
            u = game.graph.utilities[:, cls]
            assert np.allclose(u, u[:, :1])


def test_both_collision_rules_draw_the_same_graphs():
    stated = random_game(4, 7, graph_rng(0, 4, 7, 3))
    colliders = random_game(4, 7, graph_rng(0, 4, 7, 3), scoring='colliders')
    assert stated.graph.fingerprint == colliders.graph.fingerprint
    assert colliders.scoring == 'colliders' and colliders.max_reward >= stated.max_reward


def test_impossible_cell():
    with pytest.raises(ConfigError, match=r'1 <= robots <= locations, got \(4, 3\)'):
        random_game(4, 3, np.random.default_rng(0))
