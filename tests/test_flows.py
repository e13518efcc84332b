"""Flow fields: closed forms, Rotne-Prager consistency, incompressibility, far fields, fig. 5 data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biflag.analysis import flows
from biflag.model import metrics
from biflag.model.hydro import mobility_matrix
from biflag.model.kernel import simulate
from biflag.model.params import TRANSIENT, Params
from biflag.model.policies import sign_policy
from biflag.model.trajectory import Trajectory

ETA = 1.7  # not 1, so that a missing eta shows


@pytest.fixture(scope="module")
def stroke() -> Trajectory:
    """The R_b = 6 sign-policy stroke of fig. 5 (period about 710 steps), three periods after the transient."""
    return simulate(sign_policy(-6, 9.5, 1.5), Params(R_b=6), 5500)


def three_beads(rng: np.random.Generator, dim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, forces and radii of three well-separated beads (z = 0 if dim = 3)."""
    pos = np.zeros((3, dim))
    pos[:, :2] = [[0.0, 0.0], [9.0, 3.0], [8.0, -4.0]]
    forces = np.zeros((3, dim))
    forces[:, :2] = rng.normal(size=(3, 2))
    return pos, forces, np.array([5.0, 1.0, 1.5])


def numerical_gradient(u, x: np.ndarray, h: float) -> np.ndarray:
    """du_a/dx_b at points x (k, 3) by central differences, shape (k, 3, 3) [a, b]."""
    e = h * np.eye(3)
    return np.stack([(u(x + e[b]) - u(x - e[b])) / (2 * h) for b in range(3)], axis=-1)


def test_single_stokeslet_matches_oseen(rng):
    """R = 0: u = F/(8 pi eta r) (1 + r r/r^2), in the plane and in 3D."""
    for dim in (2, 3):
        r0, force = rng.normal(size=dim), rng.normal(size=dim)
        points = r0 + rng.normal(scale=5.0, size=(7, 4, dim))
        s = points - r0
        r = np.linalg.norm(s, axis=-1, keepdims=True)
        expected = (force + s * (s @ force)[..., None] / r**2) / (8 * math.pi * ETA * r)
        got = flows.flow_field(points, r0[None], force[None], np.zeros(1), ETA)
        np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_plane_is_the_z0_slice_of_the_3d_field(rng):
    pos, forces, radii = three_beads(rng, 3)
    points = np.zeros((50, 3))
    points[:, :2] = rng.uniform(-30, 30, size=(50, 2))
    full = flows.flow_field(points, pos, forces, radii, ETA)
    np.testing.assert_array_equal(full[:, 2], 0.0)
    np.testing.assert_allclose(flows.flow_field(points[:, :2], pos[:, :2], forces[:, :2], radii, ETA), full[:, :2])


def test_bead_surface_moves_with_the_stokes_velocity(rng):
    """At |r - r_i| = R_i, in every direction, the fluid moves at F/(6 pi eta R): the 1/(8 pi eta) prefactor.

    With the paper's printed 1/(6 pi) it would move 4/3 times too fast.
    """
    radius, force = 2.5, rng.normal(size=3)
    n = rng.normal(size=(20, 3))
    points = radius * n / np.linalg.norm(n, axis=-1, keepdims=True)
    got = flows.flow_field(points, np.zeros((1, 3)), force[None], np.array([radius]), ETA)
    np.testing.assert_allclose(got, np.broadcast_to(force / (6 * math.pi * ETA * radius), got.shape), rtol=1e-12)


def test_faxen_corrected_flow_is_the_rotne_prager_cross_mobility(rng):
    """u_j(r_i) + (R_i^2/6) lap u_j(r_i) = M_ij F_j, lap by central differences in 3D."""
    pos, forces, radii = three_beads(rng, 3)
    mobility = mobility_matrix(pos, radii, ETA)
    h = 1e-3
    for i in range(3):
        for j in range(3):
            if i == j:
                continue

            def u(x, j=j):
                return flows.flow_field(x, pos[j : j + 1], forces[j : j + 1], radii[j : j + 1], ETA)

            x = pos[i : i + 1]
            e = h * np.eye(3)
            laplacian = sum(u(x + e[b]) - 2 * u(x) + u(x - e[b]) for b in range(3)) / h**2
            faxen = u(x) + radii[i] ** 2 / 6 * laplacian
            np.testing.assert_allclose(faxen[0], mobility[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] @ forces[j], rtol=1e-7)


def test_divergence_free_in_3d_but_not_in_the_plane(rng):
    """div u = 0 needs d u_z/dz: by the z -> -z mirror symmetry u_z = 0 at z = 0 but its z derivative is not."""
    pos, forces, radii = three_beads(rng, 3)
    points = rng.uniform(-15, 25, size=(200, 3))
    points[:100, 2] = 0.0  # half in the plane of the beads
    far = np.min(np.linalg.norm(points[:, None] - pos, axis=-1) - radii, axis=-1) > 1.0
    grad = numerical_gradient(lambda x: flows.flow_field(x, pos, forces, radii, ETA), points[far], 1e-4)
    scale = np.abs(grad).max(axis=(1, 2))
    np.testing.assert_array_less(np.abs(np.trace(grad, axis1=1, axis2=2)), 1e-6 * scale)
    in_plane = far[:100]
    planar_div = grad[: in_plane.sum(), 0, 0] + grad[: in_plane.sum(), 1, 1]
    assert np.median(np.abs(planar_div) / scale[: in_plane.sum()]) > 1e-2


def test_force_free_far_field_decays_as_inverse_square(rng):
    """Angle-averaged |u| ~ r^slope between r = 50 and 500: -2 without net force, -1 with one."""
    params = Params()
    pos = params.initial_positions()
    forces = rng.normal(size=(3, 2))
    forces -= forces.mean(axis=0)
    r = np.geomspace(50, 500, 20)
    angle = np.linspace(0, 2 * math.pi, 64, endpoint=False)
    points = pos.mean(axis=0) + r[:, None, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    def slope(f: np.ndarray) -> float:
        speed = np.linalg.norm(flows.flow_field(points, pos, f, params.radii, ETA), axis=-1).mean(axis=-1)
        return np.polyfit(np.log(r), np.log(speed), 1)[0]

    assert slope(forces) == pytest.approx(-2, abs=0.05)
    assert slope(forces + [0.3, 0.0]) == pytest.approx(-1, abs=0.05)


def test_body_grid_is_indexed_row_y_column_x():
    grid = flows.body_grid(10.0, 5)
    assert grid.shape == (5, 5, 2)
    np.testing.assert_array_equal(grid[0, :, 0], [-10, -5, 0, 5, 10])
    np.testing.assert_array_equal(grid[:, 0, 1], [-10, -5, 0, 5, 10])
    np.testing.assert_array_equal(grid[:, 2, 0], 0.0)


def test_the_stroke_swims_forward(stroke):
    assert metrics.speed(stroke) > 0.01


def test_snapshots_are_at_the_six_sixths_of_a_period(stroke):
    c = metrics.stroke_crossings(stroke, TRANSIENT)
    t0, period = c[0], c[1] - c[0]
    times = stroke.time[flows.snapshot_steps(stroke, TRANSIENT)]
    np.testing.assert_array_less(np.abs(times - (t0 + np.arange(1, 7) * period / 6)), stroke.params.dt / 2 + 1e-9)
    snaps = flows.flow_snapshots(stroke, np.array([[50.0, 0.0]]), TRANSIENT)
    np.testing.assert_allclose([s.time for s in snaps], times - t0)


def test_snapshots_are_lab_flow_in_the_body_frame(stroke):
    """Body at the origin; the flow is the lab-frame field at r_1 + offset, forces the total bead forces."""
    grid = flows.body_grid(30.0, 8)
    p = stroke.params
    for snap, n in zip(flows.flow_snapshots(stroke, grid, TRANSIENT), flows.snapshot_steps(stroke, TRANSIENT)):
        np.testing.assert_array_equal(snap.positions[0], 0.0)
        np.testing.assert_allclose(snap.positions + stroke.positions[n, 0], stroke.positions[n])
        np.testing.assert_array_equal(snap.forces, stroke.forces[n])
        lab = flows.flow_field(stroke.positions[n, 0] + grid, stroke.positions[n], stroke.forces[n], p.radii, p.eta)
        np.testing.assert_allclose(snap.flow, lab, rtol=1e-10, atol=1e-14)


def test_averaged_flow_is_finite_and_a_dipole_far_on_the_axis(stroke):
    """Far on the axis, the odd-in-x part of the averaged u_x is sign(x) (3 D_xx - tr D)/(8 pi eta x^2).

    D = Sum_i F_i r_i (origin-free: force-free), averaged over the period with each Euler
    step weighted by its overlap with it. The even part (source dipoles, quadrupole) falls off faster.
    """
    assert np.all(np.isfinite(flows.averaged_flow(stroke, flows.body_grid(30.0, 10), TRANSIENT)))

    c = metrics.stroke_crossings(stroke, TRANSIENT)
    t = stroke.time
    weights = np.clip(np.minimum(t[1:], c[1]) - np.maximum(t[:-1], c[0]), 0, None) / (c[1] - c[0])
    moment = np.einsum("n,nbi,nbj->ij", weights, stroke.forces, stroke.positions[:-1])
    strength = (3 * moment[0, 0] - np.trace(moment)) / (8 * math.pi * stroke.params.eta)

    x = np.array([400.0, 800.0])
    points = np.stack([np.column_stack([x, 0 * x]), np.column_stack([-x, 0 * x])])
    u = flows.averaged_flow(stroke, points, TRANSIENT)
    np.testing.assert_allclose(u[..., 1], 0.0, atol=1e-12)
    odd = (u[0, :, 0] - u[1, :, 0]) / 2
    np.testing.assert_allclose(odd * x**2, strength, rtol=1e-2)
    assert strength > 0  # extensile on the axis: a pusher, as the paper finds


def test_dipole_cycle(stroke):
    cycle = flows.dipole_cycle(stroke, TRANSIENT)
    period = np.diff(metrics.stroke_crossings(stroke, TRANSIENT)[:2])[0]
    assert cycle.time[0] <= 0 < cycle.time[1] and cycle.time[-1] < period <= cycle.time[-1] + stroke.params.dt
    assert cycle.mean == pytest.approx(metrics.dipole_mean(stroke, TRANSIENT), rel=1e-3)
    assert cycle.mean > 0  # pusher on average, as the paper finds
    assert cycle.p.min() < 0 < cycle.p.max()  # puller in the power stroke, pusher in the recovery
    steps = flows.snapshot_steps(stroke, TRANSIENT)
    np.testing.assert_array_equal(cycle.mark_p, metrics.force_dipole(stroke)[steps])
    np.testing.assert_allclose(cycle.mark_time, np.arange(1, 7) * period / 6, atol=stroke.params.dt / 2 + 1e-9)


def test_a_swimmer_at_rest_has_no_flow_cycle():
    """Issue 34's swimmer at rest (R_b = 7): no period to take snapshots in or to average over."""
    still = simulate(sign_policy(-4.05, 8.97, -0.79), Params(R_b=7), 13000)
    points = flows.body_grid(30.0, 4)
    for analysis in (flows.snapshot_steps, flows.dipole_cycle, lambda traj: flows.averaged_flow(traj, points),
                     lambda traj: flows.flow_snapshots(traj, points)):
        with pytest.raises(metrics.NoStroke, match="the swimmer stops"):
            analysis(still)
