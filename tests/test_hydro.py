"""The pair hydrodynamics: the generalized Rotne-Prager-Yamakawa mobility and its in-plane divergence.

Oracles: the paper's eq. M written out term by term (beads apart), and pygrpy's `muTT`
(Zuk et al. 2014, every regime; GPL-3.0, a test dependency only, never imported by biflag).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pygrpy.grpy_tensors import muTT

from biflag.model.hydro import (
    check_distinct,
    check_no_overlap,
    grpy_coefficients,
    in_plane_divergence,
    mobility_matrix,
    overlap_depth,
    pair_block,
    rpy_coefficients,
)

PAIRS = ((0, 1), (0, 2), (1, 2))


def _random_config(rng, radii):
    """Three beads in the plane, well separated."""
    while True:
        pos = rng.uniform(-12, 12, size=(3, 2))
        try:
            check_no_overlap(pos, radii * 1.05)
            return pos
        except ValueError:
            pass


def _regimes(pos, radii):
    """Per pair: 'far', 'overlap' or 'inside'."""
    out = []
    for i, j in PAIRS:
        d = np.linalg.norm(pos[i] - pos[j])
        out.append("far" if d > radii[i] + radii[j] else "overlap" if d > abs(radii[i] - radii[j]) else "inside")
    return out


def _plain_rotne_prager(pos3, radii, eta):
    """Eq. M written out term by term for one pair at a time, 3D (beads apart)."""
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


def pygrpy_mobility(pos, radii, eta=1.0):
    """pygrpy's translational mobility (eta = 1 there) as a (3N, 3N) matrix, divided by eta; pos (N, 2) lies in z = 0."""
    n = len(radii)
    pos3 = np.column_stack([pos, np.zeros(n)]) if np.shape(pos)[1] == 2 else pos
    return muTT(np.asarray(pos3, float), np.asarray(radii, float)).transpose(0, 2, 1, 3).reshape(3 * n, 3 * n) / eta


def test_far_apart_the_mobility_is_eq_M(rng):
    for _ in range(50):
        radii = np.array([rng.uniform(1.5, 8), 1.0, 1.0])
        pos = _random_config(rng, radii)
        eta = rng.uniform(0.5, 2)
        M = mobility_matrix(pos, radii, eta)
        assert np.allclose(M, M.T, rtol=0, atol=1e-15)
        np.testing.assert_allclose(M, _plain_rotne_prager(np.column_stack([pos, np.zeros(3)]), radii, eta),
                                   rtol=1e-13, atol=1e-16)


def test_the_mobility_is_pygrpys_in_every_regime(rng):
    """Random planar triangles, a third of the pairs overlapping and some beads inside the body: to 1e-12."""
    seen = set()
    for _ in range(400):
        radii = np.array([rng.uniform(1.5, 8), rng.uniform(0.5, 1.5), 1.0])
        pos = rng.uniform(-1, 1, size=(3, 2)) * rng.uniform(1, 12)
        seen.update(_regimes(pos, radii))
        M, ref = mobility_matrix(pos, radii), pygrpy_mobility(pos, radii)
        np.testing.assert_allclose(M, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert seen == {"far", "overlap", "inside"}


def test_the_jitted_blocks_are_the_matrix_blocks(rng):
    """The time loop's pair blocks (jitted, in-plane) equal the numpy matrix's x-y blocks; z stays decoupled."""
    for _ in range(100):
        radii = np.array([rng.uniform(1.5, 8), 1.0, 1.0])
        pos = rng.uniform(-8, 8, size=(3, 2))
        M = mobility_matrix(pos, radii, 1.3)
        for i, j in PAIRS:
            dx, dy = pos[i] - pos[j]
            d = np.hypot(dx, dy)
            xx, xy, yy = pair_block(*grpy_coefficients(d, 1 / d, radii[i], radii[j], 1.3), dx, dy)
            np.testing.assert_allclose([[xx, xy], [xy, yy]], M[3 * i : 3 * i + 2, 3 * j : 3 * j + 2], rtol=1e-13)
            assert np.allclose(M[3 * i + 2, 3 * j : 3 * j + 2], 0)  # in-plane forces move beads in-plane


def test_far_apart_the_general_coefficients_are_the_papers_bit_for_bit(rng):
    """Beads apart, the generalized tensor is the paper's, operation for operation (the noise-free path's)."""
    for _ in range(200):
        ri, rj = rng.uniform(0.5, 8, 2)
        d = (ri + rj) * rng.uniform(1.0001, 5)
        assert grpy_coefficients(d, 1 / d, ri, rj, 1.0) == rpy_coefficients(1 / d, ri * ri + rj * rj, 1.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(1.05, 9), st.floats(0.3, 1.5), st.lists(st.floats(-10, 10), min_size=6, max_size=6))
def test_positive_definite_in_every_configuration(r_body, r_flag, xy):
    radii = np.array([r_body, r_flag, 1.0])
    pos = np.reshape(xy, (3, 2))
    if min(np.linalg.norm(pos[i] - pos[j]) for i, j in PAIRS) < 1e-6:
        return  # coincident beads: refused (check_distinct)
    assert np.linalg.eigvalsh(mobility_matrix(pos, radii)).min() > 0


@pytest.mark.parametrize("ri, rj", [(5.0, 1.0), (1.0, 1.0), (8.0, 1.0), (1.0, 3.0)])
def test_continuous_where_the_regimes_meet(ri, rj):
    """At d = R_i + R_j and d = |R_i - R_j| the coefficients of both sides agree (to O(epsilon) in d)."""
    for edge in {ri + rj, abs(ri - rj)} - {0.0}:
        below, above = (grpy_coefficients(d, 1 / d, ri, rj, 1.0) for d in (edge * (1 - 1e-12), edge * (1 + 1e-12)))
        np.testing.assert_allclose(below, above, rtol=1e-9, atol=1e-9 * abs(below[0]))


def numeric_divergence(pos: np.ndarray, radii: np.ndarray, dims: int, h: float = 1e-5,
                       mobility=mobility_matrix) -> np.ndarray:
    """sum_j d M_ij / d r_j per bead (N, 3) by central differences of `mobility` (pos3, radii) -> (3N, 3N) (default
    the numpy one), over the first `dims` coordinates."""
    n = len(pos)
    pos3 = np.column_stack([pos, np.zeros(n)])
    out = np.zeros((n, 3))
    for j in range(n):
        for b in range(dims):
            up, down = pos3.copy(), pos3.copy()
            up[j, b] += h
            down[j, b] -= h
            dM = (mobility(up, radii) - mobility(down, radii)) / (2 * h)
            out += dM[:, 3 * j + b].reshape(n, 3)
    return out


@pytest.mark.parametrize("regime", ["far", "overlap", "inside"])
def test_divergence_free_in_3d_but_not_in_the_plane(rng, regime):
    """In every regime the 3D tensor has zero divergence; confined to the plane, the drift is `in_plane_divergence`.

    Configurations keep 0.01 R_f from the regime edges, so that h = 1e-5 never crosses one.
    """
    radii = np.array([5.0, 1.0, 1.0])
    checked = 0
    while checked < 5:
        pos = rng.uniform(-8, 8, size=(3, 2))
        gaps = [abs(np.linalg.norm(pos[i] - pos[j]) - edge) for i, j in PAIRS
                for edge in (radii[i] + radii[j], abs(radii[i] - radii[j]))]
        if regime not in _regimes(pos, radii) or min(gaps) < 0.01 or min(
                np.linalg.norm(pos[i] - pos[j]) for i, j in PAIRS) < 0.1:
            continue
        checked += 1
        full = numeric_divergence(pos, radii, dims=3)
        planar = numeric_divergence(pos, radii, dims=2)
        scale = np.abs(planar).max()
        assert scale > 1e-5  # the planar drift is really there
        np.testing.assert_allclose(full, 0.0, atol=1e-6 * scale)  # central differences: error O(h^2)
        np.testing.assert_allclose(planar[:, :2], in_plane_divergence(pos, radii), rtol=1e-6, atol=1e-6 * scale)


def test_overlap_depth():
    radii = np.array([5.0, 1.0, 1.0])
    pos = np.array([[[0, 0], [5.5, 0], [0, 20]], [[0, 0], [8, 0], [0, 20]]], dtype=float)
    np.testing.assert_allclose(overlap_depth(pos, radii), [0.5, -2.0])


def test_overlap_coincidence_and_nan_are_named():
    radii = np.array([5.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="beads 1 and 2 overlap"):
        check_no_overlap(np.array([[0, 0], [5.5, 0], [0, 20]]), radii)
    with pytest.raises(ValueError, match="NaN"):
        check_no_overlap(np.array([[0, np.nan], [8, 0], [0, 20]]), radii)
    check_distinct(np.array([[0, 0], [5.5, 0], [0, 1]]), radii)  # overlapping is fine, coincident is not
    with pytest.raises(ValueError, match="beads 2 and 3 are at the same point"):
        check_distinct(np.array([[0, 0], [8, 0], [8, 0]]), radii)
