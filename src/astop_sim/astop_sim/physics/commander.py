"""
The Crazyflie firmware's command layer for a fleet, ROS-free: what a Crazyswarm2 server drives.

Per robot, as the firmware (commander, high-level commander, planner, supervisor) does it:

* **Priority.** Low-level setpoints (``cmd_position``, ``cmd_full_state``) take over from the
  high-level commander and stop its plan. ``notify_setpoints_stop`` hands control back: the
  last low-level setpoint stays valid for ``remain_valid_millisecs``, and a high-level command
  (``land``, ``go_to``, ...) must follow within it. High-level commands are refused while
  low-level setpoints are in control.
* **Commander watchdog** (on by default, :attr:`CommanderConfig.watchdog`): when low-level
  setpoints stop arriving without ``notify_setpoints_stop``, the drone levels off after
  ``level_after`` (0.5 s: horizontal control off, height kept) and its motors are cut after
  ``shutdown_after`` (2 s): it falls and stays locked (the firmware's ``Locked`` state, reboot
  required; here until :meth:`Commander.reset`). The same lock follows a notify that no
  high-level command followed in time.
* **High-level commands** are smooth planned moves of the given duration
  (:func:`~astop_sim.physics.planner.plan_move`): ``takeoff`` (from the ground to an absolute
  height), ``land`` (to an absolute height, then touch down and stop the motors), ``go_to``
  (absolute, or relative to the current setpoint, yaw included) and uploaded trajectories
  (``timescale``, ``reversed``, ``relative``: shifted to start at the current setpoint).
  Planned moves start from the current setpoint while the high-level commander flies, else
  from the measured state.
* **Group masks**: a command with group mask 0 addresses every robot; otherwise a robot whose
  own mask (``hlCommander.groupmask``) shares a bit with it (:func:`in_group`).
* ``emergency`` cuts the motors and locks the robot; ``arm(False)`` cuts the motors until
  ``arm(True)``.

Commands that cannot be honoured raise :class:`~astop_sim.physics.errors.CommandRefused` with
the reason and change nothing: a go_to before takeoff, a goal outside the geofence, NaN, an
unknown trajectory, a command to a locked robot. All times are simulation seconds.

:meth:`Commander.update` is called once per control tick with the measured state and returns
what the onboard controller must do (:class:`Output`), only where that changed or a plan moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple, Sequence

from astop_sim.physics.errors import CommandRefused, PhysicsError
from astop_sim.physics.geofence import Geofence
from astop_sim.physics.planner import Piece, plan_move, Sample, Trajectory
import numpy as np

#: Output kinds: motors off; fly a setpoint; land at (x, y) and stop the motors; level off.
OFF, SETPOINT, LAND, LEVEL = 'off', 'setpoint', 'land', 'level'
#: Group mask that addresses every robot.
ALL_GROUPS = 0
#: Lock reasons of the commander watchdog (setpoints stopped, or no command after a notify).
WATCHDOG_LOCKS = ('commander watchdog', 'no high-level command followed')


def in_group(group_mask: int, own_mask: int) -> bool:
    """
    Return whether a command sent to ``group_mask`` addresses a robot of mask ``own_mask``.

    The firmware's rule: mask 0 means every robot; otherwise the masks must share a bit.
    """
    return group_mask == ALL_GROUPS or (group_mask & own_mask) != 0


@dataclass(frozen=True)
class CommanderConfig:
    """Settings of the simulated command layer."""

    watchdog: bool = True
    """Emulate the commander watchdog (level off, then cut the motors)."""
    level_after: float = 0.5
    """Age of the last low-level setpoint after which the drone levels off, s."""
    shutdown_after: float = 2.0
    """Age of the last low-level setpoint after which the motors are cut, s."""
    max_duration: float = 600.0
    """Longest duration of a planned move, s."""
    min_height: float = 0.05
    """Lowest take-off height, m (above the landing height of the controller)."""
    trajectory_memory: int = 31
    """Trajectory pieces a robot can store (the firmware's 4 KiB trajectory memory)."""
    fence: Geofence = field(default_factory=Geofence)
    """Box every goal must lie in."""

    def __post_init__(self) -> None:
        """
        Check the times and sizes.

        :raises PhysicsError: naming the field at fault.
        """
        if not (0 < self.level_after < self.shutdown_after and math.isfinite(self.shutdown_after)):
            raise PhysicsError('CommanderConfig: need 0 < level_after < shutdown_after, got '
                               f'{self.level_after!r}, {self.shutdown_after!r}')
        if not (math.isfinite(self.max_duration) and self.max_duration > 0):
            raise PhysicsError(f'CommanderConfig.max_duration must be > 0, got '
                               f'{self.max_duration!r}')
        if not (isinstance(self.trajectory_memory, int) and self.trajectory_memory >= 1):
            raise PhysicsError('CommanderConfig.trajectory_memory must be an integer >= 1, got '
                               f'{self.trajectory_memory!r}')


class Output(NamedTuple):
    """What a robot's onboard controller must do from this tick on."""

    kind: str
    """OFF, SETPOINT, LAND or LEVEL."""
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Setpoint (SETPOINT) or landing point (LAND, z unused), m."""
    yaw: float = 0.0
    """Yaw setpoint, rad."""
    velocity: tuple[float, float, float] | None = None
    """Velocity feed-forward, m/s (SETPOINT)."""
    acceleration: tuple[float, float, float] | None = None
    """Acceleration feed-forward, m/s^2 (SETPOINT)."""
    planned: bool = False
    """True for a planned move (flown without the controller's landing rule)."""


@dataclass
class _Robot:
    """State of one robot's command layer."""

    armed: bool = True
    locked: str = ''
    """Why the robot is locked ('' when it is not)."""
    low_level: bool = False
    """Low-level setpoints are in control."""
    ll_time: float = -math.inf
    ll_until: float | None = None
    """After notify_setpoints_stop: end of the last low-level setpoint's validity."""
    notified_at: float = 0.0
    blocked: bool = False
    """Low-level setpoints are dropped until the next high-level command (after a reset)."""
    ll_last: Output | None = None
    stage: str = ''
    """Watchdog stage applied: '' or LEVEL."""
    flying: bool = False
    """The high-level commander flies (a plan or a hold)."""
    landing: bool = False
    plan: Trajectory | None = None
    plan_t0: float = 0.0
    hold: Sample | None = None
    applied: str = OFF
    """Kind of the last output given to the controller."""
    memory: list[Piece | None] = field(default_factory=list)
    trajectories: dict[int, tuple[int, int]] = field(default_factory=dict)
    """Trajectory id -> (first piece, number of pieces) in memory."""


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(float(v)) for v in values)


class Commander:
    """
    The command layers of ``n`` robots.

    :param n: number of robots.
    :param config: settings.
    :raises PhysicsError: for n < 1.
    """

    def __init__(self, n: int, config: CommanderConfig | None = None) -> None:
        if not (isinstance(n, int) and n >= 1):
            raise PhysicsError(f'a commander needs n >= 1 robots, got {n!r}')
        self.n = n
        self.config = config if config is not None else CommanderConfig()
        self.robots = [self._fresh() for _ in range(n)]
        self.positions = np.zeros((n, 3))
        self.velocities = np.zeros((n, 3))
        self.yaws = np.zeros(n)
        self.motors_on = np.zeros(n, dtype=bool)

    def _fresh(self) -> _Robot:
        return _Robot(memory=[None] * self.config.trajectory_memory)

    # ----------------------------------------------------------------------------- state
    def observe(self, positions: np.ndarray, velocities: np.ndarray, yaws: np.ndarray,
                motors_on: np.ndarray) -> None:
        """
        Take the measured state that commands start from (world frame, m, m/s, rad).

        :param positions: shape (n, 3).
        :param velocities: shape (n, 3).
        :param yaws: shape (n,).
        :param motors_on: shape (n,) bool: whether each robot's motors run.
        """
        self.positions[:] = positions
        self.velocities[:] = velocities
        self.yaws[:] = yaws
        self.motors_on[:] = motors_on

    def locked(self, i: int) -> str:
        """Return the reason robot ``i`` is locked, or an empty string."""
        return self.robots[i].locked

    def armed(self, i: int) -> bool:
        """Return whether robot ``i`` is armed."""
        return self.robots[i].armed

    def blocked(self, i: int) -> bool:
        """Whether robot ``i`` drops low-level setpoints (after a reset, until a command)."""
        return self.robots[i].blocked

    def watchdog_fired(self, i: int) -> bool:
        """Return whether robot ``i`` is locked because its low-level setpoints stopped."""
        return self.robots[i].locked.startswith(WATCHDOG_LOCKS)

    def in_control(self, i: int) -> str:
        """Return 'low_level', 'high_level' (flying a plan or holding) or 'idle'."""
        r = self.robots[i]
        if r.low_level:
            return 'low_level'
        return 'high_level' if r.flying else 'idle'

    def awaiting(self, i: int, now: float) -> tuple[str, float] | None:
        """
        Return what robot ``i``'s client owes it now and for how long, or None.

        ('setpoint', age of the last one) while a low-level stream keeps it flying;
        ('command', time since notify_setpoints_stop) while the high-level command that must
        follow a notify has not come. None otherwise (nothing is due).
        """
        r = self.robots[i]
        if not r.low_level or not self.motors_on[i] or r.locked:
            return None
        if r.ll_until is None:
            return 'setpoint', now - r.ll_time
        return 'command', now - r.notified_at

    def reset(self, i: int, block_low_level: bool = True) -> None:
        """
        Reboot robot ``i``: armed, unlocked, idle, trajectory memory cleared.

        :param block_low_level: drop low-level setpoints until the robot's next high-level
            command (the simulator's reset: a client still streaming for what came before the
            reset cannot fly the robot).
        """
        self.robots[i] = self._fresh()
        self.robots[i].blocked = block_low_level

    # ----------------------------------------------------------------------------- commands
    def _usable(self, r: _Robot) -> None:
        if r.locked:
            raise CommandRefused(f'the robot is locked ({r.locked}); reset it first')
        if not r.armed:
            raise CommandRefused('the robot is disarmed; arm it first')

    def _high_level(self, r: _Robot) -> None:
        self._usable(r)
        if r.low_level and r.ll_until is None:
            raise CommandRefused('low-level setpoints are in control; call notify_setpoints_stop '
                                 'first')

    def _check_duration(self, duration: float) -> float:
        duration = float(duration)
        if not (math.isfinite(duration) and 0 < duration <= self.config.max_duration):
            raise CommandRefused(f'duration must be in (0, {self.config.max_duration:g}] s, '
                                 f'got {duration:.6g}')
        return duration

    def _check_goal(self, goal: Sequence[float]) -> None:
        if not _finite(goal):
            raise CommandRefused('goal is not finite')
        fence = self.config.fence
        if not fence.contains(goal):
            shown = ', '.join(f'{v:.3g}' for v in goal)
            raise CommandRefused(f'goal ({shown}) is outside the geofence x in '
                                 f'[{fence.x[0]:g}, {fence.x[1]:g}], y in [{fence.y[0]:g}, '
                                 f'{fence.y[1]:g}], z in [{fence.z[0]:g}, {fence.z[1]:g}] m')

    def _start(self, i: int, now: float) -> Sample:
        """
        State a new plan of robot ``i`` starts from.

        The high-level commander's current setpoint while it flies; else (after low-level
        setpoints, on the ground) the measured state, as the firmware's planner is told it.
        """
        r = self.robots[i]
        if r.flying and not r.low_level:
            if r.plan is not None:
                return r.plan.sample(now - r.plan_t0)
            if r.hold is not None:
                return r.hold
        return Sample(self.positions[i].copy(), self.velocities[i].copy(), np.zeros(3),
                      float(self.yaws[i]), 0.0)

    def _fly(self, i: int, now: float, plan: Trajectory, landing: bool = False) -> None:
        r = self.robots[i]
        r.blocked = False
        r.plan, r.plan_t0, r.hold = plan, now, None
        r.flying, r.landing = True, landing
        r.low_level, r.ll_until, r.ll_last, r.stage = False, None, None, ''

    def takeoff(self, i: int, now: float, height: float, duration: float) -> None:
        """
        Take off from the ground to an absolute ``height`` (m) in ``duration`` s.

        :raises CommandRefused: when the robot flies already, or for a bad height or duration.
        """
        r = self.robots[i]
        self._high_level(r)
        if r.flying or r.low_level:  # the planner is not idle (a touchdown may still end)
            raise CommandRefused('the robot is flying already')
        duration = self._check_duration(duration)
        start = self.positions[i]
        goal = (float(start[0]), float(start[1]), float(height))
        if not (math.isfinite(height) and height >= self.config.min_height):
            raise CommandRefused(f'height must be >= {self.config.min_height:g} m, got '
                                 f'{float(height):.6g}')
        self._check_goal(goal)
        yaw = float(self.yaws[i])
        self._fly(i, now, plan_move(start, yaw, goal, yaw, duration))

    def land(self, i: int, now: float, height: float, duration: float) -> None:
        """
        Descend to an absolute ``height`` (m) in ``duration`` s, then touch down, motors off.

        :raises CommandRefused: when the robot is not flying or lands already.
        """
        r = self.robots[i]
        self._high_level(r)
        if not (r.flying or r.low_level):
            raise CommandRefused('the robot is not flying')
        if r.landing:
            raise CommandRefused('the robot is landing already')
        duration = self._check_duration(duration)
        if not (math.isfinite(height) and height >= 0.0):
            raise CommandRefused(f'height must be >= 0 m, got {float(height):.6g}')
        start = self._start(i, now)
        goal = (float(start.position[0]), float(start.position[1]), float(height))
        self._check_goal(goal)
        self._fly(i, now, plan_move(start.position, start.yaw, goal, start.yaw, duration,
                                    start.velocity, start.acceleration, start.yaw_rate),
                  landing=True)

    def go_to(self, i: int, now: float, goal: Sequence[float], yaw: float, duration: float,
              relative: bool = False) -> None:
        """
        Fly to ``goal`` (m) with ``yaw`` (rad) in ``duration`` s; relative to the setpoint.

        :raises CommandRefused: before takeoff, for a goal outside the geofence or not finite.
        """
        r = self.robots[i]
        self._high_level(r)
        if not (r.flying or r.low_level):
            raise CommandRefused('the robot is not flying; take off first')
        duration = self._check_duration(duration)
        if not _finite(list(goal) + [yaw]):
            raise CommandRefused('goal or yaw is not finite')
        start = self._start(i, now)
        target = np.asarray(goal, dtype=float) + (start.position if relative else 0.0)
        target_yaw = float(yaw) + (start.yaw if relative else 0.0)
        self._check_goal(target)
        self._fly(i, now, plan_move(start.position, start.yaw, target, target_yaw, duration,
                                    start.velocity, start.acceleration, start.yaw_rate))

    def upload_trajectory(self, i: int, trajectory_id: int, piece_offset: int,
                          pieces: Sequence[Piece]) -> None:
        """
        Store ``pieces`` at ``piece_offset`` of robot ``i``'s memory as ``trajectory_id``.

        :raises CommandRefused: when they do not fit the trajectory memory.
        """
        memory = self.robots[i].memory
        if not pieces:
            raise CommandRefused('no pieces')
        if piece_offset + len(pieces) > len(memory):
            raise CommandRefused(f'pieces {piece_offset}..{piece_offset + len(pieces) - 1} do not '
                                 f'fit the trajectory memory of {len(memory)} pieces')
        memory[piece_offset:piece_offset + len(pieces)] = list(pieces)
        self.robots[i].trajectories[int(trajectory_id)] = (int(piece_offset), len(pieces))

    def start_trajectory(self, i: int, now: float, trajectory_id: int, timescale: float,
                         reversed_: bool, relative: bool) -> None:
        """
        Fly uploaded trajectory ``trajectory_id`` (relative: from the current setpoint).

        :raises CommandRefused: before takeoff, for an unknown trajectory, a bad timescale or
            a trajectory that leaves the geofence.
        """
        r = self.robots[i]
        self._high_level(r)
        if not (r.flying or r.low_level):
            raise CommandRefused('the robot is not flying; take off first')
        if trajectory_id not in r.trajectories:
            raise CommandRefused(f'no trajectory {trajectory_id} uploaded (uploaded: '
                                 f'{sorted(r.trajectories)})')
        if not (math.isfinite(timescale) and 0 < timescale <= 100.0):
            raise CommandRefused(f'timescale must be in (0, 100], got {float(timescale):.6g}')
        first, count = r.trajectories[trajectory_id]
        pieces = r.memory[first:first + count]
        if any(p is None for p in pieces):
            raise CommandRefused(f'trajectory {trajectory_id} was overwritten in memory')
        trajectory = Trajectory(pieces, timescale, reversed_)
        if relative:
            start = self._start(i, now)
            trajectory.shift = start.position - trajectory.sample(0.0).position
        if trajectory.duration > self.config.max_duration:
            raise CommandRefused(f'it lasts {trajectory.duration:.1f} s, more than '
                                 f'{self.config.max_duration:g} s')
        times = np.linspace(0.0, trajectory.duration, max(2, int(trajectory.duration * 50)))
        for t in times:
            p = trajectory.sample(float(t)).position
            if not self.config.fence.contains(p):
                shown = ', '.join(f'{v:.3g}' for v in p)
                raise CommandRefused(f'trajectory {trajectory_id} leaves the geofence at t = '
                                     f'{t:.2f} s ({shown})')
        self._fly(i, now, trajectory)

    def notify_setpoints_stop(self, i: int, now: float, remain_valid_millisecs: int) -> None:
        """
        Low-level setpoints stop: the last one stays valid ``remain_valid_millisecs`` ms.

        Does nothing when low-level setpoints are not in control.
        """
        r = self.robots[i]
        if r.low_level:
            r.ll_until = now + max(0.0, float(remain_valid_millisecs)) / 1000.0
            r.notified_at = now

    def low_level(self, i: int, now: float, position: Sequence[float], yaw: float,
                  velocity: Sequence[float] | None = None,
                  acceleration: Sequence[float] | None = None) -> None:
        """
        Take a low-level setpoint (cmd_position, cmd_full_state): it takes control.

        :raises CommandRefused: for a locked or disarmed robot (the setpoint is dropped).
        """
        r = self.robots[i]
        self._usable(r)
        if r.blocked:
            raise CommandRefused('low-level setpoints are dropped after a reset until the next '
                                 'high-level command (takeoff)')
        r.low_level, r.ll_time, r.ll_until, r.stage = True, now, None, ''
        r.plan, r.hold, r.flying, r.landing = None, None, False, False
        r.ll_last = Output(SETPOINT, tuple(float(v) for v in position), float(yaw),
                           None if velocity is None else tuple(float(v) for v in velocity),
                           None if acceleration is None else tuple(float(v) for v in acceleration))
        r.applied = ''  # give the new setpoint to the controller at the next update

    def emergency(self, i: int) -> None:
        """Cut robot ``i``'s motors and lock it."""
        self._stop(self.robots[i], 'emergency stop')

    def arm(self, i: int, on: bool) -> None:
        """Arm or disarm robot ``i`` (disarming cuts its motors)."""
        r = self.robots[i]
        if on:
            r.armed = True
        else:
            r.armed = False
            self._idle(r)

    def _idle(self, r: _Robot) -> None:
        r.low_level, r.ll_until, r.ll_last, r.stage = False, None, None, ''
        r.plan, r.hold, r.flying, r.landing = None, None, False, False

    def _stop(self, r: _Robot, why: str) -> None:
        r.locked = why
        self._idle(r)

    # ----------------------------------------------------------------------------- ticking
    def update(self, now: float) -> list[Output | None]:
        """
        Advance to sim time ``now``: the controller output of each robot, None if unchanged.

        :param now: sim time, s.
        """
        cfg = self.config
        out: list[Output | None] = [None] * self.n
        for i, r in enumerate(self.robots):
            if r.locked or not r.armed:
                want = Output(OFF)
            elif r.low_level:
                want = r.ll_last
                if r.ll_until is not None:
                    if now >= r.ll_until:
                        self._stop(r, 'no high-level command followed notify_setpoints_stop')
                        want = Output(OFF)
                elif cfg.watchdog:
                    age = now - r.ll_time
                    if age > cfg.level_after and not self.motors_on[i]:
                        self._idle(r)  # landed (motors off): the stream may end
                        want = None
                    elif age > cfg.shutdown_after:
                        self._stop(r, f'commander watchdog: no setpoint for '
                                      f'{cfg.shutdown_after:g} s')
                        want = Output(OFF)
                    elif age > cfg.level_after and r.stage != LEVEL:
                        r.stage = LEVEL
                        want = Output(LEVEL)
                        r.applied = ''
                    elif r.stage == LEVEL:
                        want = None
            elif r.flying and r.plan is not None:
                s = r.plan.sample(now - r.plan_t0)
                done = now - r.plan_t0 >= r.plan.duration
                if done and r.landing:
                    want = Output(LAND, tuple(s.position.tolist()), s.yaw)
                    self._idle(r)
                else:
                    want = Output(SETPOINT, tuple(s.position.tolist()), s.yaw,
                                  tuple(s.velocity.tolist()), tuple(s.acceleration.tolist()),
                                  planned=True)
                    r.applied = ''
                    if done:
                        r.plan, r.hold = None, s
            elif r.flying:
                want = None  # holding the last planned point
            else:
                want = None if r.applied in (OFF, LAND) else Output(OFF)
            if want is not None and r.applied != want.kind:
                out[i] = want
                r.applied = want.kind
        return out
