"""Planned moves and polynomial trajectories as the firmware's high-level commander flies them."""

import math

from astop_sim.physics.errors import PhysicsError
from astop_sim.physics.planner import COEFFICIENTS, Piece, plan_move, Trajectory
import numpy as np
import pytest


def test_a_move_ends_at_the_goal_at_rest_after_its_duration():
    move = plan_move((0.0, 0.0, 0.0), 0.0, (1.0, 2.0, 1.0), 0.5, 2.0)
    end = move.sample(2.0)
    assert end.position == pytest.approx([1.0, 2.0, 1.0])
    assert end.velocity == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert end.acceleration == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert end.yaw == pytest.approx(0.5)
    assert move.sample(10.0).position == pytest.approx([1.0, 2.0, 1.0])


def test_rest_to_rest_peak_speed_is_35_16_of_the_mean():
    move = plan_move((0.0, 0.0, 1.0), 0.0, (1.0, 0.0, 1.0), 0.0, 2.0)
    speeds = [np.linalg.norm(move.sample(t).velocity) for t in np.linspace(0, 2, 401)]
    assert max(speeds) == pytest.approx(35 / 16 * 0.5, rel=1e-3)


def test_a_move_starts_with_the_given_velocity_and_acceleration():
    move = plan_move((0, 0, 1), 0.0, (2, 0, 1), 0.0, 3.0, start_velocity=(0.5, 0.1, 0.0),
                     start_acceleration=(0.2, 0.0, 0.0))
    start = move.sample(0.0)
    assert start.velocity == pytest.approx([0.5, 0.1, 0.0])
    assert start.acceleration == pytest.approx([0.2, 0.0, 0.0])


def test_yaw_turns_the_short_way_round():
    move = plan_move((0, 0, 1), math.radians(170), (0, 0, 1), math.radians(-170), 1.0)
    assert move.sample(1.0).yaw == pytest.approx(math.radians(190))


def _line_piece(vx: float, duration: float) -> Piece:
    zeros = [0.0] * COEFFICIENTS
    return Piece.make([0.0, vx] + [0.0] * 6, zeros, [1.0] + [0.0] * 7, zeros, duration)


def test_timescale_stretches_time_and_scales_the_derivatives():
    traj = Trajectory([_line_piece(1.0, 2.0)], timescale=2.0)
    assert traj.duration == pytest.approx(4.0)
    s = traj.sample(2.0)
    assert s.position == pytest.approx([1.0, 0.0, 1.0])
    assert s.velocity == pytest.approx([0.5, 0.0, 0.0])


def test_reversed_flies_from_the_end_backwards():
    traj = Trajectory([_line_piece(1.0, 1.0), _line_piece(2.0, 1.0)], reversed_=True)
    assert traj.sample(0.0).position == pytest.approx([2.0, 0.0, 1.0])
    assert traj.sample(0.5).velocity == pytest.approx([-2.0, 0.0, 0.0])
    assert traj.sample(2.0).position == pytest.approx([0.0, 0.0, 1.0])


def test_pieces_chain_and_shift_moves_every_position():
    traj = Trajectory([_line_piece(1.0, 1.0), _line_piece(2.0, 1.0)], shift=(1.0, 1.0, 0.0))
    assert traj.sample(1.5).position == pytest.approx([1.0 + 1.0, 1.0, 1.0])


def test_a_piece_needs_eight_coefficients_per_axis():
    with pytest.raises(PhysicsError, match='poly_y has 7 coefficients; a piece needs exactly 8'):
        Piece.make([0.0] * 8, [0.0] * 7, [0.0] * 8, [0.0] * 8, 1.0)


def test_a_piece_needs_finite_coefficients():
    with pytest.raises(PhysicsError, match='poly_z has a coefficient that is not finite'):
        Piece.make([0.0] * 8, [0.0] * 8, [math.nan] + [0.0] * 7, [0.0] * 8, 1.0)


def test_a_piece_needs_a_positive_duration():
    with pytest.raises(PhysicsError, match='piece duration must be finite and > 0 s, got 0'):
        Piece.make([0.0] * 8, [0.0] * 8, [0.0] * 8, [0.0] * 8, 0.0)


def test_a_move_needs_a_positive_duration():
    with pytest.raises(PhysicsError, match='duration must be finite and > 0 s, got -1'):
        plan_move((0, 0, 0), 0.0, (1, 0, 0), 0.0, -1.0)
