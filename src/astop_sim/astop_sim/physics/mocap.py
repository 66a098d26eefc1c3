"""
Motion-capture noise: what a VICON-like system adds to the true poses.

Each frame, every position gets independent Gaussian noise per axis, and every orientation
a small random rotation composed before the true one (a rotation vector in the world frame
with independent Gaussian components). The noise is drawn for :data:`BLOCK` frames at a time
and the rotations turned into left-multiplication matrices in one vectorised pass: a frame
then costs two array operations, whatever the number of drones. The stream is reproducible
from the generator's seed.
"""

from __future__ import annotations

from astop_sim.physics.errors import PhysicsError
import numpy as np

#: Frames of noise drawn at once.
BLOCK = 256


def left_product_matrices(q: np.ndarray) -> np.ndarray:
    """
    Return the matrices ``L(q)`` with ``L(q) @ p`` the Hamilton product ``q * p`` (x, y, z, w).

    :param q: quaternions, shape (..., 4).
    :return: shape (..., 4, 4).
    """
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([np.stack([w, -z, y, x], -1), np.stack([z, w, -x, y], -1),
                     np.stack([-y, x, w, z], -1), np.stack([-x, -y, -z, w], -1)], -2)


class MocapNoise:
    """
    Noise of a motion-capture stream of ``n`` drones.

    :param n: number of drones.
    :param position_std: standard deviation of the position noise per axis, m (>= 0).
    :param rotation_std: standard deviation of each rotation-vector component, rad (>= 0).
    :param rng: source of the noise (required when a deviation is > 0).
    :raises PhysicsError: for negative deviations, or noise without a generator.
    """

    def __init__(self, n: int, position_std: float, rotation_std: float,
                 rng: np.random.Generator | None = None) -> None:
        if not (position_std >= 0 and rotation_std >= 0):
            raise PhysicsError(f'noise standard deviations must be >= 0, got {position_std!r}, '
                               f'{rotation_std!r}')
        if (position_std > 0 or rotation_std > 0) and not isinstance(rng, np.random.Generator):
            raise PhysicsError('poses with noise need a numpy.random.Generator rng')
        self.n = n
        self.stds = (float(position_std), float(rotation_std))
        self.rng = rng
        self._next = BLOCK
        self._shift = np.zeros((BLOCK, n, 3))
        self._turn = np.broadcast_to(np.eye(4), (BLOCK, n, 4, 4))

    def _draw(self) -> None:
        pos_std, rot_std = self.stds
        if pos_std > 0:
            self._shift = self.rng.normal(0.0, pos_std, (BLOCK, self.n, 3))
        if rot_std > 0:
            rotvec = self.rng.normal(0.0, rot_std, (BLOCK, self.n, 3))
            angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
            half = angle / 2.0
            sinc = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-12), 0.5)
            self._turn = left_product_matrices(np.concatenate([rotvec * sinc, np.cos(half)],
                                                              axis=-1))
        self._next = 0

    def apply(self, positions: np.ndarray, quaternions: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return one frame of noisy poses.

        :param positions: true positions, m, shape (n, 3).
        :param quaternions: true unit orientations (x, y, z, w), shape (n, 4).
        :return: new arrays: positions (n, 3), m, and unit quaternions (n, 4).
        """
        if self.stds == (0.0, 0.0):
            return positions.copy(), quaternions.copy()
        if self._next == BLOCK:
            self._draw()
        k = self._next
        self._next += 1
        # The product of two unit quaternions is a unit quaternion: no renormalisation.
        return positions + self._shift[k], (self._turn[k] @ quaternions[:, :, None])[:, :, 0]
