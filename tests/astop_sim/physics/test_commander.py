"""The firmware's command layer: priorities, the commander watchdog, refused calls, groups."""

import math

from astop_sim.physics.commander import (Commander, CommanderConfig, in_group, LAND, LEVEL,
                                         OFF, SETPOINT)
from astop_sim.physics.errors import CommandRefused
from astop_sim.physics.geofence import Geofence
from astop_sim.physics.planner import Piece
import numpy as np
import pytest

FENCE = Geofence((-2.0, 2.0), (-2.0, 2.0), (0.0, 2.5))


def _commander(n=1, **kw) -> Commander:
    cmd = Commander(n, CommanderConfig(fence=FENCE, **kw))
    _observe(cmd, [(0.0, 0.0, 0.0125)] * n, motors=False)
    return cmd


def _observe(cmd, positions, motors=True):
    n = len(positions)
    cmd.observe(np.array(positions, dtype=float), np.zeros((n, 3)), np.zeros(n),
                np.full(n, motors))


def _fly(cmd, now=0.0):
    cmd.takeoff(0, now, 1.0, 2.0)
    cmd.update(now)
    _observe(cmd, [(0.0, 0.0, 1.0)])
    cmd.update(now + 2.0)


def test_takeoff_plans_a_smooth_move_to_the_absolute_height():
    cmd = _commander()
    cmd.takeoff(0, 10.0, 1.0, 2.0)
    first = cmd.update(10.0)[0]
    assert first.kind == SETPOINT and first.planned
    assert first.position[2] == pytest.approx(0.0125)
    assert cmd.update(11.0)[0].position[2] == pytest.approx((0.0125 + 1.0) / 2, abs=1e-6)
    end = cmd.update(12.0)[0]
    assert end.position == pytest.approx((0.0, 0.0, 1.0))
    assert cmd.update(13.0)[0] is None  # holds the point
    assert cmd.in_control(0) == 'high_level'


def test_go_to_relative_adds_to_the_current_setpoint():
    cmd = _commander()
    _fly(cmd)
    cmd.go_to(0, 3.0, (0.5, -0.5, 0.2), 0.0, 1.0, relative=True)
    assert cmd.update(4.0)[0].position == pytest.approx((0.5, -0.5, 1.2))


def test_land_descends_then_hands_over_a_touchdown():
    cmd = _commander()
    _fly(cmd)
    cmd.land(0, 3.0, 0.04, 2.0)
    assert cmd.update(4.0)[0].kind == SETPOINT
    out = cmd.update(5.0)[0]
    assert out.kind == LAND and out.position[:2] == pytest.approx((0.0, 0.0))
    assert cmd.in_control(0) == 'idle'


def test_a_stream_that_stops_without_notify_levels_off_then_cuts_the_motors():
    cmd = _commander()
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    assert cmd.update(3.0)[0].kind == SETPOINT
    assert cmd.update(3.4)[0] is None
    assert cmd.update(3.6)[0].kind == LEVEL
    assert cmd.update(4.9)[0] is None
    assert cmd.update(5.1)[0].kind == OFF
    assert cmd.locked(0) == 'commander watchdog: no setpoint for 2 s'


def test_notify_then_land_lands():
    cmd = _commander()
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    cmd.update(3.0)
    cmd.notify_setpoints_stop(0, 3.1, 100)
    cmd.land(0, 3.15, 0.04, 1.0)
    kinds = [cmd.update(t)[0] for t in (3.2, 4.2)]
    assert kinds[0].kind == SETPOINT and kinds[1].kind == LAND
    assert not cmd.locked(0)


def test_notify_without_a_command_in_time_cuts_the_motors():
    cmd = _commander()
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    cmd.update(3.0)
    cmd.notify_setpoints_stop(0, 3.0, 100)
    assert cmd.update(3.05)[0] is None
    assert cmd.update(3.11)[0].kind == OFF
    assert cmd.locked(0) == 'no high-level command followed notify_setpoints_stop'


def test_the_watchdog_can_be_turned_off():
    cmd = _commander(watchdog=False)
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    cmd.update(3.0)
    assert all(cmd.update(t)[0] is None for t in (4.0, 10.0, 100.0))


def test_a_landed_drone_may_stop_streaming():
    cmd = _commander()
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 0.0), 0.0)
    cmd.update(3.0)
    _observe(cmd, [(0.0, 0.0, 0.0125)], motors=False)
    cmd.update(10.0)
    assert not cmd.locked(0) and cmd.in_control(0) == 'idle'


def test_emergency_cuts_and_locks():
    cmd = _commander()
    _fly(cmd)
    cmd.emergency(0)
    assert cmd.update(3.0)[0].kind == OFF
    assert cmd.locked(0) == 'emergency stop'


def test_client_owes_setpoints_then_the_command_after_notify():
    cmd = _commander()
    _fly(cmd)
    assert cmd.awaiting(0, 3.0) is None
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    assert cmd.awaiting(0, 3.3) == ('setpoint', pytest.approx(0.3))
    cmd.notify_setpoints_stop(0, 3.5, 1000)
    assert cmd.awaiting(0, 3.6) == ('command', pytest.approx(0.1))


def test_after_a_reset_setpoints_wait_for_the_next_takeoff():
    cmd = _commander()
    cmd.reset(0)
    with pytest.raises(CommandRefused, match='dropped after a reset until the next'):
        cmd.low_level(0, 1.0, (0.0, 0.0, 1.0), 0.0)
    cmd.takeoff(0, 1.0, 1.0, 1.0)
    cmd.low_level(0, 1.5, (0.0, 0.0, 1.0), 0.0)
    assert cmd.in_control(0) == 'low_level'


def test_trajectory_upload_and_relative_start():
    cmd = _commander()
    _fly(cmd)
    zeros = [0.0] * 8
    piece = Piece.make([1.0, 0.5] + [0.0] * 6, zeros, [1.0] + [0.0] * 7, zeros, 2.0)
    cmd.upload_trajectory(0, 3, 0, [piece])
    cmd.start_trajectory(0, 3.0, 3, 1.0, False, relative=True)
    assert cmd.update(4.0)[0].position == pytest.approx((0.5, 0.0, 1.0))


@pytest.mark.parametrize('call, error', [
    (lambda c: c.go_to(0, 0.0, (1.0, 0.0, 1.0), 0.0, 1.0), 'not flying; take off first'),
    (lambda c: c.land(0, 0.0, 0.04, 1.0), 'the robot is not flying'),
    (lambda c: c.takeoff(0, 0.0, math.nan, 1.0), 'height must be >= 0.05 m, got nan'),
    (lambda c: c.takeoff(0, 0.0, 1.0, 0.0), r'duration must be in \(0, 600\] s, got 0'),
    (lambda c: c.takeoff(0, 0.0, 3.0, 1.0), r'goal \(0, 0, 3\) is outside the geofence'),
    (lambda c: c.start_trajectory(0, 0.0, 1, 1.0, False, True), 'not flying'),
    (lambda c: c.upload_trajectory(0, 0, 30, [Piece.make(*[[0.0] * 8] * 4, 1.0)] * 2),
     'pieces 30..31 do not fit the trajectory memory of 31 pieces'),
])
def test_refused_calls_on_the_ground(call, error):
    cmd = _commander()
    with pytest.raises(CommandRefused, match=error):
        call(cmd)


@pytest.mark.parametrize('call, error', [
    (lambda c: c.takeoff(0, 3.0, 1.5, 1.0), 'flying already'),
    (lambda c: c.go_to(0, 3.0, (5.0, 0.0, 1.0), 0.0, 1.0), 'outside the geofence'),
    (lambda c: c.go_to(0, 3.0, (math.nan, 0.0, 1.0), 0.0, 1.0), 'goal or yaw is not finite'),
    (lambda c: c.start_trajectory(0, 3.0, 7, 1.0, False, True), 'no trajectory 7 uploaded'),
])
def test_refused_calls_in_flight(call, error):
    cmd = _commander()
    _fly(cmd)
    with pytest.raises(CommandRefused, match=error):
        call(cmd)


def test_high_level_commands_are_refused_while_streaming():
    cmd = _commander()
    _fly(cmd)
    cmd.low_level(0, 3.0, (0.0, 0.0, 1.0), 0.0)
    with pytest.raises(CommandRefused, match='call notify_setpoints_stop first'):
        cmd.land(0, 3.1, 0.04, 1.0)


def test_a_trajectory_leaving_the_geofence_is_refused():
    cmd = _commander()
    _fly(cmd)
    zeros = [0.0] * 8
    cmd.upload_trajectory(0, 1, 0, [Piece.make([0.0, 5.0] + [0.0] * 6, zeros,
                                               [1.0] + [0.0] * 7, zeros, 1.0)])
    with pytest.raises(CommandRefused, match='trajectory 1 leaves the geofence at t = 0.4'):
        cmd.start_trajectory(0, 3.0, 1, 1.0, False, relative=False)


def test_locked_robots_refuse_everything():
    cmd = _commander()
    cmd.emergency(0)
    with pytest.raises(CommandRefused, match=r'locked \(emergency stop\); reset it first'):
        cmd.takeoff(0, 0.0, 1.0, 1.0)


def test_group_masks_as_the_firmware():
    assert in_group(0, 0) and in_group(0, 6)
    assert in_group(2, 6) and not in_group(1, 6) and not in_group(1, 0)
