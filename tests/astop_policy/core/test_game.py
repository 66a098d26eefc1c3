"""The joint reward, normalisation, normal-form games and exact symmetries."""

from astop_policy.core.errors import GameError
from astop_policy.core.game import Game, game_from_dict, load_game, LocationGame
from astop_policy.core.graph import graph_from_dict
from astop_policy.core.symmetries import SymmetrySet
import numpy as np
import pytest


def test_reward_is_mean_of_value_minus_cost(fig3):
    # locations (2, 3, 4, 5) are actions (0, 1, 2, 3)
    assert fig3.reward([1, 3]) == pytest.approx(1.0)
    assert fig3.reward([0, 1]) == pytest.approx((0.6 + 1.0) / 2)
    assert fig3.reward([2, 0]) == pytest.approx((-1.6 - 1.4) / 2)


def test_same_location_scores_zero(fig3):
    for a in range(4):
        assert fig3.reward([a, a]) == 0.0


def test_three_seat_duplicate_scores_zero(fig5):
    # two of three seats on location 6 (action 3)
    assert fig5.reward([3, 3, 4]) == 0.0
    assert fig5.reward([3, 4, 5]) == pytest.approx(1.0)


def test_reward_is_vectorised(fig5):
    joints = np.array([[3, 4, 5], [0, 1, 3], [0, 0, 0]])
    assert fig5.reward(joints) == pytest.approx([1.0, (0.8 + 0.7 + 1.0) / 3, 0.0])


def test_normalised_by_best_joint_reward(tiny_graph):
    game = LocationGame(graph_from_dict(tiny_graph))
    # utilities: seat 0 -> (3, 2), seat 1 -> (2, 3); best is <2,3> = 3.0 raw
    assert game.max_reward == pytest.approx(3.0)
    assert game.normalised(game.reward([0, 1])) == pytest.approx(1.0)
    assert game.normalised(game.reward([1, 0])) == pytest.approx(2.0 / 3.0)


def test_flat_index_round_trip(fig5):
    flat = np.arange(fig5.size)
    assert np.array_equal(fig5.flat_index(fig5.joint(flat)), flat)


def test_wrong_joint_action_length(fig3):
    with pytest.raises(GameError, match='a joint action has 2 entries'):
        fig3.reward([1, 2, 3])


def test_joint_action_out_of_range(fig3):
    with pytest.raises(GameError, match='joint action out of range'):
        fig3.reward([0, 4])


def test_normal_form_game_from_payoff():
    game = Game([[1.0, 0.0], [0.0, 0.5]], name='coordination')
    assert game.n_players == 2 and game.n_actions == (2, 2)
    assert game.normalised(game.reward([1, 1])) == pytest.approx(0.5)


def test_game_without_positive_reward():
    with pytest.raises(GameError, match='best joint reward is 0; it must be positive'):
        Game([[0.0, 0.0], [0.0, 0.0]])


def test_game_with_nan_payoff():
    with pytest.raises(GameError, match='non-finite entries'):
        Game([[1.0, float('nan')]])


def test_graph_with_no_positive_joint_reward(tiny_graph):
    for node in tiny_graph['nodes'][2:]:
        node['value'] = 0.0
    with pytest.raises(GameError, match=r'<dict>: .*best joint reward .* must be positive'):
        LocationGame(graph_from_dict(tiny_graph))


def test_game_file_with_ragged_payoff(tmp_path):
    with pytest.raises(GameError, match="x.yaml: 'payoff' must be a rectangular nested list"):
        game_from_dict({'kind': 'normal-form', 'payoff': [[1, 2], [3]]}, str(tmp_path / 'x.yaml'))


def test_load_normal_form_game_file(tmp_path):
    path = tmp_path / 'levers.yaml'
    path.write_text('kind: normal-form\nname: levers\npayoff: [[1, 0], [0, 1]]\n')
    game = load_game(path)
    assert game.name == 'levers' and not isinstance(game, LocationGame)


def test_given_symmetry_must_leave_the_game_invariant(tiny_graph):
    tiny_graph['symmetries'] = [{2: 3, 3: 2}]
    with pytest.raises(GameError, match='symmetry #0 does not leave the game invariant'):
        LocationGame(graph_from_dict(tiny_graph))


def test_fig3_interchangeable_locations(fig3):
    classes = fig3.interchangeable_classes()
    assert [c.tolist() for c in classes] == [[1, 3]]  # locations 3 and 5


def test_fig5_interchangeable_locations(fig5):
    assert [c.tolist() for c in fig5.interchangeable_classes()] == [[3, 4, 5]]


def test_colliders_rule_zeroes_only_the_robots_that_share_a_location(fig5):
    game = LocationGame(fig5.graph, scoring='colliders')
    # seats 0 and 1 on location 6, seat 2 on 7: only seat 2 keeps its 1.0
    assert game.reward([3, 3, 4]) == pytest.approx(1.0 / 3)
    assert game.reward([3, 4, 5]) == fig5.reward([3, 4, 5])
    assert game.reward([3, 3, 3]) == 0.0


def test_unknown_scoring_rule(fig3):
    with pytest.raises(GameError, match="unknown scoring rule 'gentle'"):
        LocationGame(fig3.graph, scoring='gentle')


def test_normal_form_game_has_no_scoring_rule(tmp_path):
    path = tmp_path / 'levers.yaml'
    path.write_text('kind: normal-form\npayoff: [[1, 0], [0, 1]]\n')
    with pytest.raises(GameError, match='levers.yaml: a normal-form game has no collision rule'):
        load_game(path, scoring='colliders')


def test_reward_classes_group_equal_rewards(fig3):
    key, order, offsets = fig3.reward_classes
    assert key[fig3.flat_index([1, 3])] == key[fig3.flat_index([3, 1])]
    assert key[fig3.flat_index([0, 1])] != key[fig3.flat_index([1, 3])]
    sizes = np.diff(offsets)
    assert sizes.sum() == fig3.size and sizes[key[fig3.flat_index([0, 0])]] == 4  # collisions
    assert fig3.flat[order].tolist() == sorted(fig3.flat.tolist())


def test_given_symmetries_of_fig5_are_valid(fig5):
    sym = SymmetrySet.given(fig5)
    assert len(sym.permutations) == 6  # the identity and the five listed
