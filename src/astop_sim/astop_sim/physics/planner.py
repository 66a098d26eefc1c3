"""
Piecewise-polynomial trajectories of the Crazyflie's high-level commander, ROS-free.

A trajectory is a list of :class:`Piece` s, each a polynomial per axis (x, y, z in metres, yaw in
radians) of degree 7, ``p(t) = sum_k c_k t^k`` for ``t`` in ``[0, duration]`` seconds, lowest
order first, as Crazyswarm2's ``TrajectoryPolynomialPiece`` and the firmware's ``pptraj``.
:class:`Trajectory` evaluates position, velocity, acceleration, yaw and yaw rate at a time since
its start, with the firmware's start options: ``timescale`` (the trajectory takes its nominal
duration times ``timescale``), ``reversed`` (flown from its end to its start) and a position
``shift`` (``relative`` starts: the first point moved to where the drone is). After its end a
trajectory holds its last point at rest.

:func:`plan_move` is the planner of takeoff, land and go_to: one 7th-order piece per axis from
a start position, velocity and acceleration (jerk zero) to a goal at rest (velocity,
acceleration and jerk zero), like the firmware's ``piecewise_plan_7th_order_no_jerk``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Sequence

from astop_sim.physics.errors import PhysicsError
import numpy as np

#: Coefficients per axis of a piece (degree 7), as the firmware and Crazyswarm2 require.
COEFFICIENTS = 8

_POWERS = np.arange(COEFFICIENTS, dtype=float)
#: Derivative factors: d/dt of t^k is k t^(k-1).
_D1 = _POWERS[1:]
_D2 = _POWERS[2:] * (_POWERS[2:] - 1)


class Sample(NamedTuple):
    """A trajectory's state at one time (world frame)."""

    position: np.ndarray
    """Position, m, shape (3,)."""

    velocity: np.ndarray
    """Velocity, m/s, shape (3,)."""

    acceleration: np.ndarray
    """Acceleration, m/s^2, shape (3,)."""

    yaw: float
    """Yaw, rad."""

    yaw_rate: float
    """Yaw rate, rad/s."""


@dataclass(frozen=True)
class Piece:
    """One polynomial piece: coefficients of x, y, z and yaw, and its duration."""

    coefficients: np.ndarray
    """Shape (4, 8): rows x, y, z (m) and yaw (rad); column k multiplies t^k."""

    duration: float
    """Length of the piece, s (> 0)."""

    @staticmethod
    def make(poly_x: Sequence[float], poly_y: Sequence[float], poly_z: Sequence[float],
             poly_yaw: Sequence[float], duration: float) -> 'Piece':
        """
        Check and build a piece from per-axis coefficient lists.

        :raises PhysicsError: unless every axis has 8 finite coefficients and the duration is
            finite and > 0.
        """
        rows = []
        for name, poly in (('x', poly_x), ('y', poly_y), ('z', poly_z), ('yaw', poly_yaw)):
            if len(poly) != COEFFICIENTS:
                raise PhysicsError(f'poly_{name} has {len(poly)} coefficients; a piece needs '
                                   f'exactly {COEFFICIENTS} per axis')
            row = np.asarray(poly, dtype=float)
            if not np.all(np.isfinite(row)):
                raise PhysicsError(f'poly_{name} has a coefficient that is not finite')
            rows.append(row)
        if not (math.isfinite(duration) and duration > 0):
            raise PhysicsError(f'piece duration must be finite and > 0 s, got {duration:.6g}')
        return Piece(np.array(rows), float(duration))


def _eval(c: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second derivative of the rows of ``c`` (4, 8) at ``t``."""
    tp = t ** _POWERS
    return c @ tp, c[:, 1:] @ (_D1 * tp[:-1]), c[:, 2:] @ (_D2 * tp[:-2])


class Trajectory:
    """
    A piecewise-polynomial trajectory as the firmware flies it.

    :param pieces: the pieces, flown in order.
    :param timescale: the trajectory takes its nominal duration times this (> 0).
    :param reversed_: fly it from its end to its start.
    :param shift: added to every position, m (relative starts).
    :raises PhysicsError: for no pieces or a timescale that is not finite and > 0.
    """

    def __init__(self, pieces: Sequence[Piece], timescale: float = 1.0, reversed_: bool = False,
                 shift: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not pieces:
            raise PhysicsError('a trajectory needs at least one piece')
        if not (math.isfinite(timescale) and timescale > 0):
            raise PhysicsError(f'timescale must be finite and > 0, got {timescale:.6g}')
        self.pieces = tuple(pieces)
        self.timescale = float(timescale)
        self.reversed = bool(reversed_)
        self.shift = np.asarray(shift, dtype=float).copy()
        self._ends = np.cumsum([p.duration for p in self.pieces])

    @property
    def nominal_duration(self) -> float:
        """Return the sum of the pieces' durations, s."""
        return float(self._ends[-1])

    @property
    def duration(self) -> float:
        """Return the duration as flown (nominal times timescale), s."""
        return self.nominal_duration * self.timescale

    def sample(self, t: float) -> Sample:
        """
        State ``t`` seconds after the start (clamped to ``[0, duration]``; at rest after the end).

        :param t: time since the start, s.
        """
        s = min(max(t / self.timescale, 0.0), self.nominal_duration)
        if self.reversed:
            s = self.nominal_duration - s
        i = min(int(np.searchsorted(self._ends, s, side='right')), len(self.pieces) - 1)
        piece = self.pieces[i]
        local = min(max(s - (self._ends[i] - piece.duration), 0.0), piece.duration)
        value, d1, d2 = _eval(piece.coefficients, local)
        if t >= self.duration:
            d1 = np.zeros(4)
            d2 = np.zeros(4)
        sign = -1.0 if self.reversed else 1.0
        d1 = d1 * (sign / self.timescale)
        d2 = d2 / (self.timescale * self.timescale)
        return Sample(value[:3] + self.shift, d1[:3], d2[:3], float(value[3]), float(d1[3]))


def _rest_to_rest_matrix(duration: float) -> np.ndarray:
    """Rows: position, velocity, acceleration and jerk of t^4..t^7 at t = duration."""
    t = duration
    k = np.arange(4, 8, dtype=float)
    return np.array([t ** k, k * t ** (k - 1), k * (k - 1) * t ** (k - 2),
                     k * (k - 1) * (k - 2) * t ** (k - 3)])


def plan_move(start: Sequence[float], start_yaw: float, goal: Sequence[float], goal_yaw: float,
              duration: float, start_velocity: Sequence[float] = (0.0, 0.0, 0.0),
              start_acceleration: Sequence[float] = (0.0, 0.0, 0.0),
              start_yaw_rate: float = 0.0) -> Trajectory:
    """
    Plan a smooth move to ``goal`` that ends at rest after ``duration`` s.

    One 7th-order piece per axis: position, velocity and acceleration as given at the start,
    jerk zero; the goal with velocity, acceleration and jerk zero. Yaw turns the short way
    round to ``goal_yaw``.

    :param start: start position, m.
    :param start_yaw: start yaw, rad.
    :param goal: goal position, m.
    :param goal_yaw: goal yaw, rad.
    :param duration: duration of the move, s (finite, > 0).
    :param start_velocity: velocity at the start, m/s.
    :param start_acceleration: acceleration at the start, m/s^2.
    :param start_yaw_rate: yaw rate at the start, rad/s.
    :raises PhysicsError: for a duration or an input that is not finite.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise PhysicsError(f'duration must be finite and > 0 s, got {duration:.6g}')
    p0 = np.append(np.asarray(start, dtype=float), start_yaw)
    v0 = np.append(np.asarray(start_velocity, dtype=float), start_yaw_rate)
    a0 = np.append(np.asarray(start_acceleration, dtype=float), 0.0)
    dyaw = (goal_yaw - start_yaw + math.pi) % (2.0 * math.pi) - math.pi
    p1 = np.append(np.asarray(goal, dtype=float), start_yaw + dyaw)
    for name, value in (('start', p0), ('start velocity', v0), ('start acceleration', a0),
                        ('goal', p1)):
        if not np.all(np.isfinite(value)):
            raise PhysicsError(f'{name} must be finite')
    t = duration
    low = np.stack([p0, v0, a0 / 2.0, np.zeros(4)], axis=1)  # c0..c3 per axis (jerk 0)
    # Conditions at the end on c4..c7: what c0..c3 leave of position, and zero derivatives.
    tl = np.arange(4, dtype=float)
    end_low = np.stack([low @ (t ** tl),
                        low[:, 1:] @ (tl[1:] * t ** (tl[1:] - 1)),
                        low[:, 2:] @ (tl[2:] * (tl[2:] - 1) * t ** (tl[2:] - 2)),
                        np.zeros(4)], axis=1)  # (4 axes, 4 conditions)
    rhs = np.stack([p1, np.zeros(4), np.zeros(4), np.zeros(4)], axis=1) - end_low
    high = np.linalg.solve(_rest_to_rest_matrix(t), rhs.T).T  # (4 axes, 4)
    piece = Piece(np.concatenate([low, high], axis=1), float(t))
    return Trajectory([piece])
