"""Motion-capture noise: statistics, rotation algebra, reproducibility, bad input."""

from astop_sim.physics.errors import PhysicsError
from astop_sim.physics.mocap import BLOCK, left_product_matrices, MocapNoise
import numpy as np
import pytest


def _hamilton(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_left_product_matrix_is_the_hamilton_product():
    rng = np.random.default_rng(1)
    a, b = _unit(rng, 5), _unit(rng, 5)
    products = (left_product_matrices(a) @ b[:, :, None])[:, :, 0]
    for k in range(5):
        np.testing.assert_allclose(products[k], _hamilton(a[k], b[k]), atol=1e-15)


def test_noise_has_the_stated_deviations():
    rng = np.random.default_rng(2)
    noise = MocapNoise(3, 0.002, 0.01, rng)
    pos = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    frames = [noise.apply(pos, quat) for _ in range(4 * BLOCK)]  # across four blocks
    shifts = np.array([p - pos for p, _ in frames])
    assert shifts.std() == pytest.approx(0.002, rel=0.05)
    quats = np.array([q for _, q in frames])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=-1), 1.0, atol=1e-12)
    # From identity, the noise quaternion's vector part is rotvec / 2 to first order.
    assert (2 * quats[..., :3]).std() == pytest.approx(0.01, rel=0.05)


def test_noise_is_reproducible_from_the_seed():
    pos, quat = np.zeros((2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    runs = []
    for _ in range(2):
        noise = MocapNoise(2, 0.001, 0.01, np.random.default_rng(7))
        runs.append(np.concatenate([np.concatenate(noise.apply(pos, quat), axis=1)
                                    for _ in range(BLOCK + 3)]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_no_noise_gives_copies_of_the_true_poses():
    pos, quat = np.ones((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]])
    out_pos, out_quat = MocapNoise(1, 0.0, 0.0).apply(pos, quat)
    np.testing.assert_array_equal(out_pos, pos)
    out_pos[0, 0] = 5.0
    assert pos[0, 0] == 1.0 and out_quat is not quat


def test_negative_deviation_is_refused():
    with pytest.raises(PhysicsError, match='must be >= 0'):
        MocapNoise(1, -0.1, 0.0, np.random.default_rng(0))
