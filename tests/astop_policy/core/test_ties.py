"""Tie statistics of location games."""

from astop_policy.core.game import LocationGame
from astop_policy.core.graph import graph_from_dict
from astop_policy.core.ties import tie_stats


def test_fig3_has_a_symmetric_optimum_and_no_other_tie(fig3):
    stats = tie_stats(fig3)
    assert stats.symmetric and stats.symmetric_optimum
    assert not stats.swap_tie and not stats.accidental_optimum and not stats.payoff_symmetry


def test_fig5_optima_are_symmetric(fig5):
    stats = tie_stats(fig5)
    assert stats.symmetric_optimum and not stats.swap_tie


def test_swapped_destinations_are_a_swap_tie(swap_game):
    stats = tie_stats(swap_game)
    assert stats.swap_tie and not stats.symmetric and not stats.accidental_optimum
    assert not stats.accidental_tie


def test_equal_rewards_on_different_locations_are_accidental(tiny_graph):
    # utilities seat 0: 2 -> 3, 3 -> 2, 4 -> 2.5; seat 1: 2 -> 2, 3 -> 3, 4 -> 2.5: the best is
    # <2,3> = 3 alone, but <2,4> = <4,3> = 2.75 on different locations (and <4,2> = <3,4>)
    tiny_graph['nodes'].append({'id': 4, 'x': 1.5, 'y': 1.0, 'value': 4.0})
    tiny_graph['edges'] += [{'from': 0, 'to': 4, 'cost': 1.5}, {'from': 1, 'to': 4, 'cost': 1.5}]
    stats = tie_stats(LocationGame(graph_from_dict(tiny_graph)))
    assert stats.accidental_tie and not stats.accidental_optimum
