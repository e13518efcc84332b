import numpy as np
import pytest

from biflag.hydro import check_no_overlap, in_plane_divergence, mobility_matrix, pair_mobility


def _random_config(rng, radii):
    """Three beads in the plane, well separated."""
    while True:
        pos = rng.uniform(-12, 12, size=(3, 2))
        try:
            check_no_overlap(pos, radii * 1.05)
            return pos
        except ValueError:
            pass


def _plain_rotne_prager(pos3, radii, eta):
    """Eq. M written out term by term for one pair at a time, 3D."""
    n = len(pos3)
    M = np.zeros((3 * n, 3 * n))
    for i in range(n):
        for j in range(n):
            if i == j:
                block = np.eye(3) / (6 * np.pi * eta * radii[i])
            else:
                r = pos3[i] - pos3[j]
                d = np.sqrt(r @ r)
                block = (
                    np.eye(3)
                    + np.outer(r, r) / d**2
                    + (radii[i] ** 2 + radii[j] ** 2) / d**2 * (np.eye(3) / 3 - np.outer(r, r) / d**2)
                ) / (8 * np.pi * eta * d)
            M[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] = block
    return M


def test_mobility_is_symmetric_positive_definite_and_equals_eq_M(rng):
    for _ in range(50):
        radii = np.array([rng.uniform(1.5, 8), 1.0, 1.0])
        pos = _random_config(rng, radii)
        eta = rng.uniform(0.5, 2)
        M = mobility_matrix(pos, radii, eta)
        assert np.allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0
        pos3 = np.column_stack([pos, np.zeros(3)])
        np.testing.assert_allclose(M, _plain_rotne_prager(pos3, radii, eta), rtol=1e-13, atol=1e-16)


def test_jitted_pair_block_equals_numpy_matrix(rng):
    for _ in range(50):
        radii = np.array([rng.uniform(1.5, 8), 1.0, 1.0])
        pos = _random_config(rng, radii)
        M = mobility_matrix(pos, radii, 1.3)
        for i, j in ((0, 1), (0, 2), (1, 2)):
            dx, dy = pos[i] - pos[j]
            xx, xy, yy = pair_mobility(dx, dy, 1 / np.hypot(dx, dy), radii[i] ** 2 + radii[j] ** 2, 1.3)
            np.testing.assert_allclose([[xx, xy], [xy, yy]], M[3 * i : 3 * i + 2, 3 * j : 3 * j + 2], rtol=1e-13)
            assert np.allclose(M[3 * i + 2, 3 * j : 3 * j + 2], 0)  # in-plane forces move beads in-plane


def test_overlap_and_nan_are_named():
    radii = np.array([5.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="beads 1 and 2 overlap"):
        check_no_overlap(np.array([[0, 0], [5.5, 0], [0, 20]]), radii)
    with pytest.raises(ValueError, match="NaN"):
        check_no_overlap(np.array([[0, np.nan], [8, 0], [0, 20]]), radii)


def _numeric_divergence(pos: np.ndarray, radii: np.ndarray, dims: int, h: float = 1e-5) -> np.ndarray:
    """sum_j d M_ij / d r_j by central differences of the numpy mobility, over the first `dims` coordinates."""
    n = len(pos)
    pos3 = np.column_stack([pos, np.zeros(n)])
    out = np.zeros((n, 3))
    for j in range(n):
        for b in range(dims):
            up, down = pos3.copy(), pos3.copy()
            up[j, b] += h
            down[j, b] -= h
            dM = (mobility_matrix(up, radii) - mobility_matrix(down, radii)) / (2 * h)
            out += dM[:, 3 * j + b].reshape(n, 3)
    return out


def test_rotne_prager_is_divergence_free_in_3d_but_not_in_the_plane(rng):
    """The 3D tensor has zero divergence; confined to the plane, the drift is `in_plane_divergence`."""
    radii = np.array([5.0, 1.0, 1.0])
    checked = 0
    while checked < 5:
        pos = rng.uniform(-12, 12, size=(3, 2))
        if min(np.linalg.norm(pos[i] - pos[j]) - radii[i] - radii[j] for i, j in ((0, 1), (0, 2), (1, 2))) < 0.5:
            continue
        checked += 1
        full = _numeric_divergence(pos, radii, dims=3)
        planar = _numeric_divergence(pos, radii, dims=2)
        scale = np.abs(planar).max()
        assert scale > 1e-5  # the planar drift is really there
        np.testing.assert_allclose(full, 0.0, atol=1e-6 * scale)  # central differences: error O(h^2)
        np.testing.assert_allclose(planar[:, :2], in_plane_divergence(pos, radii), rtol=1e-6, atol=1e-6 * scale)
