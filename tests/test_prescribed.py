"""Prescribed kinematics: force balance, the Najafi-Golestanian limit, reciprocity, reversal, torque."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biflag.model.hydro import mobility_matrix
from biflag.model.prescribed import PrescribedStroke, force_free

RADII = np.array([5.0, 1.0, 1.0])
OMEGA = 0.4
PERIOD = 2 * math.pi / OMEGA


def random_shapes(rng: np.random.Generator, n: int) -> np.ndarray:
    """n random flagella positions relative to the body, no two beads overlapping, shape (n, 2, 2)."""
    rel = rng.uniform(-15, 15, size=(10 * n, 2, 2))
    pos = np.concatenate([np.zeros((10 * n, 1, 2)), rel], axis=1)
    gaps = [np.linalg.norm(pos[:, i] - pos[:, j], axis=-1) - RADII[i] - RADII[j] for i, j in ((0, 1), (0, 2), (1, 2))]
    return rel[np.all(np.array(gaps) > 0, axis=0)][:n]


def test_force_free_solution_is_force_free_and_satisfies_v_eq_MF(rng: np.random.Generator) -> None:
    rel_pos, rel_vel, eta = random_shapes(rng, 50), rng.normal(size=(50, 2, 2)), 1.3
    v1, F = force_free(rel_pos, rel_vel, RADII, eta)
    assert v1.shape == (50, 2) and F.shape == (50, 3, 2)
    np.testing.assert_allclose(F.sum(axis=1), 0, atol=1e-13 * np.abs(F).max())
    for p, u, v, f in zip(rel_pos, rel_vel, v1, F):
        pos = np.vstack([[0.0, 0.0], p])
        velocities = (mobility_matrix(pos, RADII, eta) @ np.column_stack([f, np.zeros(3)]).ravel()).reshape(3, 3)
        np.testing.assert_allclose(velocities[:, :2], v + np.vstack([[0.0, 0.0], u]), atol=1e-12)
        np.testing.assert_allclose(velocities[:, 2], 0, atol=1e-15)


def test_overlapping_beads_are_rejected() -> None:
    with pytest.raises(ValueError, match="overlap"):
        force_free(np.array([[[5.5, 0.0], [8.0, 0.0]]]), np.zeros((1, 2, 2)), RADII)


def najafi_golestanian(L: float, a: float, d: float, dphi: float) -> PrescribedStroke:
    """Collinear three-sphere swimmer: bead 1 at one end, arms L1 = L + d cos wt, L2 = L + d cos(wt + dphi)."""

    def position(t: np.ndarray) -> np.ndarray:
        L1, L2 = L + d * np.cos(OMEGA * t), L + d * np.cos(OMEGA * t + dphi)
        return np.stack([np.stack([L1, 0 * t], -1), np.stack([L1 + L2, 0 * t], -1)], axis=1)

    def velocity(t: np.ndarray) -> np.ndarray:
        u1, u2 = -d * OMEGA * np.sin(OMEGA * t), -d * OMEGA * np.sin(OMEGA * t + dphi)
        return np.stack([np.stack([u1, 0 * t], -1), np.stack([u1 + u2, 0 * t], -1)], axis=1)

    return PrescribedStroke(position, velocity, PERIOD, np.full(3, a))


def test_najafi_golestanian_limit() -> None:
    """Mean speed -> 7 a d^2 w sin(dphi) / (24 L^2) for a, d << L (Golestanian & Ajdari 2008).

    Sign, established numerically: with dphi > 0 (arm 2, away from bead 1, leads in
    phase) the swimmer moves towards -x, i.e. towards bead 1's end: v_x = -7 a d^2 w sin(dphi) / (24 L^2).
    The corrections are O(a/L) (the relative error roughly halves as L doubles).
    """
    a = d = 1.0
    dphi = math.pi / 3
    errors = []
    for L in (10.0, 20.0, 30.0):
        v = najafi_golestanian(L, a, d, dphi).mean_velocity(64)
        assert v[1] == 0.0
        errors.append(v[0] / (-7 * a * d**2 * OMEGA * math.sin(dphi) / (24 * L**2)) - 1)
    assert errors[0] > errors[1] > errors[2] > 0
    assert errors[2] < 0.05


def test_mean_velocity_is_spectrally_converged() -> None:
    stroke = najafi_golestanian(10.0, 1.0, 1.0, math.pi / 2)
    np.testing.assert_allclose(stroke.mean_velocity(32), stroke.mean_velocity(256), rtol=1e-12)


def test_reciprocal_stroke_gives_no_net_motion() -> None:
    """Both flagella slide back and forth along fixed, non-parallel segments, driven by one s(t)."""
    start, direction = np.array([[9.0, 3.0], [8.0, -4.0]]), np.array([[1.0, 0.5], [-0.3, 1.0]])

    def position(t: np.ndarray) -> np.ndarray:
        return start + (np.sin(OMEGA * t) + 0.4 * np.cos(2 * OMEGA * t))[:, None, None] * direction

    def velocity(t: np.ndarray) -> np.ndarray:
        return OMEGA * (np.cos(OMEGA * t) - 0.8 * np.sin(2 * OMEGA * t))[:, None, None] * direction

    stroke = PrescribedStroke(position, velocity, PERIOD, RADII)
    v1, _ = stroke.solve(np.linspace(0, PERIOD, 50))
    np.testing.assert_allclose(stroke.mean_velocity(), 0, atol=1e-12 * np.abs(v1).max())
    assert np.abs(v1).max() > 1e-3  # the body does move within the stroke


def circle_stroke(omega: float, mirror: bool) -> PrescribedStroke:
    """Flagella on circles of radius 2 around (9, +-4): counter-rotating mirror images, or co-rotating copies."""
    centre, radius, flip = np.array([[9.0, 4.0], [9.0, -4.0]]), 2.0, np.array([1.0, -1.0 if mirror else 1.0])

    def position(t: np.ndarray) -> np.ndarray:
        ring = radius * np.stack([np.cos(omega * t), np.sin(omega * t)], axis=-1)
        return centre + np.stack([ring, ring * flip], axis=1)

    def velocity(t: np.ndarray) -> np.ndarray:
        ring = radius * omega * np.stack([-np.sin(omega * t), np.cos(omega * t)], axis=-1)
        return np.stack([ring, ring * flip], axis=1)

    return PrescribedStroke(position, velocity, 2 * math.pi / abs(omega), RADII)


@pytest.mark.parametrize("mirror", [True, False])
def test_reversed_circular_stroke_reverses_the_velocity(mirror: bool) -> None:
    forward, backward = circle_stroke(OMEGA, mirror).mean_velocity(), circle_stroke(-OMEGA, mirror).mean_velocity()
    assert np.linalg.norm(forward) > 1e-4
    np.testing.assert_allclose(backward, -forward, rtol=1e-10, atol=1e-16)
    if mirror:
        assert forward[1] == pytest.approx(0, abs=1e-15)


def test_torque_vanishes_for_a_mirror_symmetric_stroke() -> None:
    t = np.linspace(0, PERIOD, 40)
    symmetric, co_rotating = circle_stroke(OMEGA, True), circle_stroke(OMEGA, False)
    _, F = symmetric.solve(t)
    scale = np.abs(F).max() * np.abs(symmetric.position(t)).max()
    np.testing.assert_allclose(symmetric.torque(t), 0, atol=1e-14 * scale)
    # the co-rotating stroke's torque is not zero, and is the same about any origin, e.g. (-3, 7)
    _, F = co_rotating.solve(t)
    r = np.concatenate([np.zeros((len(t), 1, 2)), co_rotating.position(t)], axis=1) - np.array([-3.0, 7.0])
    torque = np.sum(r[..., 0] * F[..., 1] - r[..., 1] * F[..., 0], axis=1)
    np.testing.assert_allclose(co_rotating.torque(t), torque, atol=1e-12 * scale)
    assert np.abs(torque).max() > 0.1 * scale


def test_distances_and_displacement_agree_with_the_mean_velocity() -> None:
    stroke = circle_stroke(OMEGA, True)
    v = stroke.mean_velocity()
    t, x1 = stroke.body_displacement()
    assert t[-1] == pytest.approx(PERIOD) and len(t) == len(x1)
    np.testing.assert_allclose(x1[-1], v * PERIOD, rtol=1e-12, atol=1e-16)
    d_power, d_recov = stroke.stroke_distances()
    assert d_power - d_recov == pytest.approx(v[0] * PERIOD, rel=1e-10)
    assert d_recov > 0 and d_power > 0
    # the forward and backward motion are the period integrals of max(+-v_1x, 0)
    v1, _ = stroke.solve(np.arange(4096) * (PERIOD / 4096))
    expected = [np.maximum(sign * v1[:, 0], 0).mean() * PERIOD for sign in (1, -1)]
    np.testing.assert_allclose(stroke.stroke_distances(1024), expected, rtol=1e-4)
