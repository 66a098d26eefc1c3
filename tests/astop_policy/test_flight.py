"""The ROS-free mission: take off, fly the path, end with notify + land; no phase skipped."""

import math

from astop_policy.core.errors import ConfigError
from astop_policy.flight import (FlightConfig, IDLE_MARGIN, LAND_HEIGHT, Mission,
                                 PEAK_OVER_MEAN, TAKEOFF_RETRY, TAKEOFF_TRIES)
import pytest


class FakeDrone:
    """A drone that follows commands exactly (setpoints at once, planned moves at their end)."""

    def __init__(self) -> None:
        self.position = (0.0, 0.0, 0.0)
        self.log: list = []

    def apply(self, actions) -> None:
        for a in actions:
            self.log.append(a)
            if a.kind in ('position', 'full_state', 'go_to'):
                self.position = a.position
            elif a.kind == 'takeoff':
                self.position = a.position
            elif a.kind == 'land':
                self.position = (a.position[0], a.position[1], 0.0125)


def _fly(mission, drone, dt=0.05, limit=20000):
    t = 0.0
    for _ in range(limit):
        drone.apply(mission.step(t, drone.position))
        if mission.done:
            return t
        t += dt
    raise AssertionError('mission did not end')


def _kinds(log):
    out = []
    for a in log:
        if not out or out[-1] != a.kind:
            out.append(a.kind)
    return out


def test_position_mission_takes_off_streams_then_notifies_and_lands():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0), (1.75, 0.75)], FlightConfig(height=1.0))
    _fly(mission, drone)
    assert _kinds(drone.log) == ['takeoff', 'position', 'notify_setpoints_stop', 'land']
    takeoff = drone.log[0]
    assert takeoff.position == (0.0, 0.0, 1.0)
    assert takeoff.duration == pytest.approx(1.0 / 0.5)
    land = drone.log[-1]
    assert land.position == pytest.approx((1.75, 0.75, LAND_HEIGHT))
    assert mission.phase == 'done' and not mission.failed and not mission.timed_out


def test_a_landing_ends_only_when_its_land_plan_has_run_its_duration():
    """Touching down early is not the end: the firmware refuses a take-off until then."""
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(height=1.0))
    t, sent = 0.0, None
    while not mission.done:
        actions = mission.step(t, drone.position)
        drone.apply(actions)
        if any(a.kind == 'land' for a in actions):
            sent, duration = t, [a for a in actions if a.kind == 'land'][0].duration
        t += 0.05
    assert sent is not None and t - 0.05 >= sent + duration - 1e-9


def test_a_take_off_waits_for_the_previous_land_plan():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(), not_before=1.0)
    assert mission.step(0.5, (0.0, 0.0, 0.01)) == []
    assert [a.kind for a in mission.step(1.0, (0.0, 0.0, 0.01))] == ['takeoff']


def test_stream_keeps_the_speed_limit():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(2.0, 0.0)], FlightConfig(speed=0.5))
    _fly(mission, drone, dt=0.1)
    stream = [a.position for a in drone.log if a.kind == 'position']
    steps = [math.dist(a, b) for a, b in zip(stream, stream[1:])]
    assert max(steps) <= 0.5 * 0.1 + 1e-9


def test_full_state_carries_the_carrot_velocity():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_mode='full_state'))
    _fly(mission, drone)
    moving = [a.velocity for a in drone.log if a.kind == 'full_state' and a.velocity[0] > 0]
    assert moving and all(v == pytest.approx((0.8, 0.0, 0.0)) for v in moving)


def test_go_to_mode_uses_one_go_to_per_waypoint_and_no_stream():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0), (1.0, 1.0)], FlightConfig(command_mode='go_to'))
    _fly(mission, drone)
    assert _kinds(drone.log) == ['takeoff', 'go_to', 'land']
    go_tos = [a for a in drone.log if a.kind == 'go_to']
    assert [a.position for a in go_tos] == [(1.0, 0.0, 1.0), (1.0, 1.0, 1.0)]
    assert go_tos[0].duration == pytest.approx(PEAK_OVER_MEAN * 1.0 / 0.8)


def test_hover_ends_with_notify_and_go_to_at_height():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(on_goal='hover', height=0.8))
    _fly(mission, drone)
    assert _kinds(drone.log)[-2:] == ['notify_setpoints_stop', 'go_to']
    assert drone.log[-1].position == pytest.approx((1.0, 0.0, 0.8))


def _on_the_ground(mission, until, dt=0.05):
    """Step a drone that never leaves the ground; return the times of its take-offs."""
    times, t = [], 0.0
    while t <= until:
        if any(a.kind == 'takeoff' for a in mission.step(t, (0.0, 0.0, 0.01))):
            times.append(t)
        t += dt
    return times


def test_a_refused_take_off_is_sent_again():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig())
    times = _on_the_ground(mission, 1.2)
    assert times[0] == 0.0 and len(times) == 2
    assert times[1] == pytest.approx(TAKEOFF_RETRY, abs=0.06)
    assert mission.takeoffs == 2 and mission.phase == 'takeoff' and not mission.failed


def test_a_take_off_is_sent_at_most_takeoff_tries_times():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_timeout=1.0))
    times = _on_the_ground(mission, 60.0)
    assert len(times) == TAKEOFF_TRIES
    assert mission.failed == 'take-off not confirmed by the measured position'


def test_the_next_take_off_waits_for_the_land_plan_from_the_servers_answer():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(0.5, 0.0)], FlightConfig(height=1.0))
    t = 0.0
    while not any(a.kind == 'land' for a in drone.log):
        drone.apply(mission.step(t, drone.position))
        t += 0.05
    land = drone.log[-1]
    assert mission.idle_at == pytest.approx(t - 0.05 + land.duration + IDLE_MARGIN)
    mission.acknowledged(t + 3.0)  # the land call was answered 3 s later (sim time)
    assert mission.idle_at == pytest.approx(t + 3.0 + land.duration + IDLE_MARGIN)


def test_takeoff_must_be_confirmed_before_cruising():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig())
    assert mission.step(0.0, (0.0, 0.0, 0.01))[0].kind == 'takeoff'
    for t in (0.5, 1.0, 5.0):  # still on the ground: no setpoint, however much time passes
        assert mission.step(t, (0.0, 0.0, 0.01)) == []
    assert mission.phase == 'takeoff'


def test_unconfirmed_takeoff_gives_up_and_lands():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_timeout=1.0))
    mission.step(0.0, (0.0, 0.0, 0.01))
    actions, t = [], 0.0
    while not actions and t < 10.0:  # 2 s of take-off plus 1 s, stepped at 20 Hz
        t += 0.05
        actions = mission.step(t, (0.0, 0.0, 0.3))
    assert [a.kind for a in actions] == ['land']
    assert 3.0 < t < 3.2
    assert mission.failed == 'take-off not confirmed by the measured position'


def test_a_clock_jump_does_not_consume_the_path():
    mission = Mission((0.0, 0.0), [(3.0, 0.0)], FlightConfig(max_tick=0.1))
    mission.step(0.0, None)
    mission.step(0.1, (0.0, 0.0, 1.0))
    [action] = mission.step(100.0, (0.0, 0.0, 1.0))  # the clock jumped 99.9 s
    assert action.kind == 'position'
    assert action.position[0] == pytest.approx(0.08)  # one tick at most
    assert mission.phase == 'cruise'


def test_the_carrot_waits_for_a_lagging_drone():
    mission = Mission((0.0, 0.0), [(3.0, 0.0)], FlightConfig(max_lag=0.3))
    mission.step(0.0, None)
    mission.step(0.1, (0.0, 0.0, 1.0))
    t, last = 0.1, None
    for _ in range(100):
        t += 0.1
        [action] = mission.step(t, (0.0, 0.0, 1.0))  # the drone does not move
        last = action.position
    assert math.dist(last, (0.0, 0.0, 1.0)) == pytest.approx(0.3)


def test_goal_must_be_reached_before_landing():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig())
    mission.step(0.0, None)
    mission.step(0.1, (0.0, 0.0, 1.0))
    t = 0.1
    for _ in range(200):  # the drone stops 10 cm short
        t += 0.05
        actions = mission.step(t, (0.9, 0.0, 1.0))
        assert [a.kind for a in actions] == ['position']


def test_deadline_ends_the_flight_where_the_drone_is():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(3.0, 0.0)], FlightConfig(), deadline=2.0)
    _fly(mission, drone)
    assert mission.timed_out
    assert _kinds(drone.log)[-2:] == ['notify_setpoints_stop', 'land']
    assert drone.log[-1].position[0] < 3.0


def test_end_stops_the_flight_like_a_deadline_but_is_not_a_timeout():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(3.0, 0.0)], FlightConfig())
    drone.apply(mission.step(0.0, drone.position))
    drone.apply(mission.step(0.1, drone.position))
    mission.end()
    drone.apply(mission.step(0.2, drone.position))
    assert mission.ended and not mission.timed_out
    assert _kinds(drone.log)[-2:] == ['notify_setpoints_stop', 'land']


def test_bad_height():
    with pytest.raises(ConfigError, match=r'height must be in \[0.2, 3.0\] m, got 5'):
        Mission((0, 0), [(1, 0)], FlightConfig(height=5))


def test_bad_command_mode():
    with pytest.raises(ConfigError, match='command_mode must be one of'):
        FlightConfig(command_mode='velocity').validate()


def test_bad_on_goal():
    with pytest.raises(ConfigError, match='on_goal must be one of'):
        FlightConfig(on_goal='crash').validate()


def test_end_during_the_landing_lets_it_finish():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig())
    t = 0.0
    while mission.phase != 'landing':
        drone.apply(mission.step(t, drone.position))
        t += 0.05
    mission.end()
    assert not mission.ended
    for _ in range(100):  # the land plan runs its duration (2 s from cruise height)
        drone.apply(mission.step(t, drone.position))
        t += 0.05
    assert mission.done and not mission.ended and not mission.timed_out


def test_the_carrot_rests_on_the_goal_at_zero_velocity_before_the_flight_ends():
    drone = FakeDrone()
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_mode='full_state',
                                                             settle=0.3))
    _fly(mission, drone)
    stream = [a for a in drone.log if a.kind == 'full_state']
    at_goal = [a for a in stream if a.position == pytest.approx((1.0, 0.0, 1.0))]
    assert len(at_goal) >= 6  # 0.3 s at 20 Hz
    assert all(a.velocity == (0.0, 0.0, 0.0) for a in at_goal)


def test_a_takeoff_a_little_off_the_start_node_is_confirmed():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig())
    mission.step(0.0, (0.08, 0.0, 0.01))
    mission.step(3.0, (0.08, 0.0, 1.0))
    assert mission.phase == 'cruise'


def test_the_wait_for_the_takeoff_starts_when_the_server_answers():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_timeout=1.0))
    mission.step(0.0, (0.0, 0.0, 0.01))
    mission.acknowledged(10.0)  # the call waited 10 s for the service to be discovered
    assert mission.step(12.5, (0.0, 0.0, 0.5)) == []
    assert mission.phase == 'takeoff' and not mission.failed


def test_a_drone_kept_off_its_goal_lands_where_it_is_after_hold_goal():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(hold_goal=2.0))
    mission.step(0.0, None)
    mission.step(0.1, (0.0, 0.0, 1.0))
    t, kinds, x = 0.1, [], 0.0
    while not kinds and t < 20:
        t += 0.05
        actions = mission.step(t, (x, 0.0, 1.0))
        kinds = [a.kind for a in actions if a.kind != 'position']
        for a in actions:
            if a.kind == 'position':  # it follows the carrot, but another drone holds the
                x = min(a.position[0], 0.92)  # goal: it gets no closer than 8 cm
    assert kinds == ['notify_setpoints_stop', 'land']
    assert 3.0 < t < 4.0  # 1.25 s to bring the carrot there, then 2 s on the goal


def test_a_clock_jump_does_not_end_the_wait_for_the_takeoff():
    mission = Mission((0.0, 0.0), [(1.0, 0.0)], FlightConfig(command_timeout=1.0, max_tick=0.1))
    mission.step(0.0, (0.0, 0.0, 0.01))
    mission.step(0.05, (0.0, 0.0, 0.01))
    assert mission.step(50.0, (0.0, 0.0, 0.3)) == []  # the clock jumped (a stall, a freeze)
    assert mission.phase == 'takeoff' and not mission.failed
