"""Symmetry groups: the location rule, the payoff search against brute force, OP's draws."""

import itertools

from astop_policy.core.errors import GameError
from astop_policy.core.game import Game
from astop_policy.core.randgraph import graph_rng, random_game
from astop_policy.core.symmetries import payoff_group, SymmetrySet
from astop_policy.core.ties import tie_stats
import numpy as np
import pytest


def cycle_game():
    """Levers 0, 1, 2 pay 1.0 for <i, i+1 mod 3> only; lever 3 pays 0.8 with itself."""
    payoff = np.zeros((4, 4))
    for i in range(3):
        payoff[i, (i + 1) % 3] = 1.0
    payoff[3, 3] = 0.8
    return Game(payoff, name='cycle3')


def _brute_orbits(table):
    """Orbits of the group of all per-seat permutations preserving ``table``, by enumeration."""
    perms = [list(itertools.permutations(range(m))) for m in table.shape]
    group = []
    for combo in itertools.product(*perms):
        moved = table
        for k, p in enumerate(combo):
            moved = np.take(moved, p, axis=k)
        if np.array_equal(moved, table):
            group.append(combo)
    return [[min(g[k][x] for g in group) for x in range(m)] for k, m in enumerate(table.shape)]


def test_payoff_search_matches_brute_force_on_small_games():
    rng = np.random.default_rng(0)
    for _ in range(80):
        shape = tuple(int(v) for v in rng.integers(2, 4, size=int(rng.integers(2, 4))))
        table = rng.integers(0, 3, size=shape).astype(float)
        found = payoff_group(table, 1e-9)
        assert found.complete
        assert [o.tolist() for o in found.orbits] == _brute_orbits(table)


def test_every_generator_preserves_the_payoff():
    table = np.random.default_rng(3).integers(0, 2, size=(3, 3, 3)).astype(float)
    for perm in payoff_group(table, 1e-9).generators:
        moved = table
        for k, p in enumerate(perm):
            moved = np.take(moved, p, axis=k)
        assert np.array_equal(moved, table)


def test_the_three_cycle_is_found():
    game = cycle_game()
    sym = SymmetrySet.exact(game)
    assert sym.method == 'payoff search' and sym.complete
    assert [c.tolist() for c in sym.orbit_classes(0)] == [[0, 1, 2]]
    assert [c.tolist() for c in sym.orbit_classes(1)] == [[0, 1, 2]]
    # no transposition of two levers, applied to both seats, preserves this payoff
    for i, j in itertools.combinations(range(3), 2):
        perm = np.arange(4)
        perm[[i, j]] = perm[[j, i]]
        assert not np.array_equal(game.payoff[np.ix_(perm, perm)], game.payoff)


def test_search_bounded_by_its_budget_says_so():
    # no exchange of two levers is a symmetry of the 3-cycle game, so the search must refine
    sym = SymmetrySet.searched(cycle_game(), budget=2)
    assert not sym.complete
    assert 'CUT SHORT' in sym.describe() and 'may be larger' in sym.describe()


@pytest.mark.parametrize('index', range(6))
def test_location_rule_classes_lie_in_payoff_orbits(index):
    game = random_game(3, 7, graph_rng(11, 3, 7, index))
    rule, search = SymmetrySet.location_rule(game), SymmetrySet.searched(game)
    for k in range(game.n_players):
        for cls in rule.orbit_classes(k):
            assert len(set(search.orbits[k][cls].tolist())) == 1
    if not tie_stats(game).payoff_symmetry:
        assert all(np.array_equal(a, b) for a, b in zip(rule.orbits, search.orbits))


def test_fig3_and_fig5_location_groups(fig3, fig5):
    assert SymmetrySet.exact(fig3).describe() == 'exact (location rule): {3,5}'
    assert SymmetrySet.exact(fig5).describe() == 'exact (location rule): {6,7,8}'


def test_exact_symmetry_sends_an_action_uniformly_within_its_class(fig5):
    sym = SymmetrySet.exact(fig5)
    images = sym.permute(np.full(30000, 3), 1, np.random.default_rng(0))
    counts = np.bincount(images, minlength=6)
    assert counts[:3].sum() == 0
    assert counts[3:] / 30000 == pytest.approx([1 / 3] * 3, abs=0.02)


def test_exact_symmetry_fixes_actions_outside_classes(fig5):
    sym = SymmetrySet.exact(fig5)
    images = sym.permute(np.array([0, 1, 2] * 100), 2, np.random.default_rng(1))
    assert images.tolist() == [0, 1, 2] * 100


def test_given_symmetries_include_the_identity(fig3):
    sym = SymmetrySet.given(fig3)
    assert sym.permutations.tolist() == [[0, 1, 2, 3], [0, 3, 2, 1]]
    images = sym.permute(np.full(20000, 1), 1, np.random.default_rng(2))
    assert np.mean(images == 3) == pytest.approx(0.5, abs=0.02)


def test_averaging_matrix_of_an_orbit_is_uniform(fig5):
    mat = SymmetrySet.exact(fig5).averaging[1]
    assert mat[3, 3:].tolist() == pytest.approx([1 / 3] * 3)
    assert mat[0].tolist() == [1, 0, 0, 0, 0, 0]


def test_given_without_any_listed():
    game = Game([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(GameError, match='no symmetries are given'):
        SymmetrySet.given(game)


def test_unknown_source(fig3):
    with pytest.raises(GameError, match="unknown symmetry source 'guess'"):
        SymmetrySet.from_source(fig3, 'guess')


def test_searched_table_of_the_wrong_shape(fig3):
    with pytest.raises(GameError, match=r'a table of shape \(3,\) is not a payoff of shape'):
        SymmetrySet.searched(fig3, np.zeros(3))


def test_trivial_when_nothing_is_symmetric():
    game = Game([[1.0, 0.0], [0.0, 0.5]])
    sym = SymmetrySet.exact(game)
    assert sym.trivial and 'none (identity only)' in sym.describe()
