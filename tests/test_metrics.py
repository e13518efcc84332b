"""Stroke metrics: each on a synthetic trajectory with a closed-form answer, then on a real stroke."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from biflag.data import results
from biflag.model import metrics, params
from biflag.model.kernel import simulate
from biflag.model.params import Params
from biflag.model.policies import sign_policy
from biflag.model.trajectory import Trajectory

PARAMS = Params()
PERIOD = 30.7  # about 313 steps of dt = 0.098: not commensurate with the time step
OMEGA = 2 * math.pi / PERIOD
STEPS = 4000
TRANSIENT = 500
T = np.arange(STEPS + 1) * PARAMS.dt
X0, DX, PHI, H = 9.0, 2.0, 0.7, 2.0  # flagella at x1 + (X0 + DX cos(wt + PHI), +-H)
V, A, PSI = 0.05, 1.5, 0.3  # x1 = V t + A sin(wt + PSI): one step back, two forward


def flagella_x(dx: float | np.ndarray = DX) -> np.ndarray:
    """The flagella's x offset from the body, X0 + dx cos(wt + PHI), dx a number or one per time."""
    return X0 + dx * np.cos(OMEGA * T + PHI)


def synthetic(coef: np.ndarray, x1_drift: float = V, amplitude: float = A, X: np.ndarray | None = None) -> Trajectory:
    """A stroke with closed-form metrics (not a solution of the model: the metrics only read arrays).

    Body at (x1(t), 0), flagella at x1 + (X(t), +-H) (X: `flagella_x()` unless given), so
    l12 = l13 = sqrt(X^2 + H^2) has the period PERIOD. Bead velocities (a cos wt, b sin wt) and
    forces (c cos wt + f, e sin wt) per bead, coefficients coef[i] = (a, b, c, e, f).
    """
    x1 = x1_drift * T + amplitude * np.sin(OMEGA * T + PSI)
    X = flagella_x() if X is None else X
    pos = np.zeros((STEPS + 1, 3, 2))
    pos[:, :, 0] = x1[:, None]
    pos[:, 1:, 0] += X[:, None]
    pos[:, 1, 1], pos[:, 2, 1] = H, -H
    c, s = np.cos(OMEGA * T[:-1])[:, None], np.sin(OMEGA * T[:-1])[:, None]
    a, b, cx, ey, f = coef.T
    vel = np.stack([a * c, b * s], axis=-1)
    force = np.stack([cx * c + f, ey * s], axis=-1)
    return Trajectory(PARAMS, pos, vel, force, np.zeros((STEPS, 3)))


@pytest.fixture
def coef(rng: np.random.Generator) -> np.ndarray:
    return rng.normal(size=(3, 5))


@pytest.fixture
def traj(coef: np.ndarray) -> Trajectory:
    return synthetic(coef)


def exact_power(coef: np.ndarray) -> float:
    """Period mean of sum_i v_i . F_i = sum_i (a c + b e) / 2."""
    a, b, c, e, _ = coef.T
    return float(np.sum(a * c + b * e) / 2)


def test_period_and_frequency(traj: Trajectory) -> None:
    m = metrics.stroke_metrics(traj, TRANSIENT)
    # crossing times are interpolated linearly near the signal's inflection points
    assert m["period"] == pytest.approx(PERIOD, rel=1e-7)
    assert m["frequency"] == pytest.approx(1 / PERIOD, rel=1e-7)
    whole = math.floor((STEPS - TRANSIENT) * PARAMS.dt / PERIOD)
    assert m["periods"] in {whole - 1, whole}


def test_speed_ignores_the_oscillation(traj: Trajectory) -> None:
    assert metrics.speed(traj, TRANSIENT) == pytest.approx(V, rel=1e-5)


def test_fitness_over_the_whole_trajectory(traj: Trajectory) -> None:
    total = STEPS * PARAMS.dt
    expected = V + A * (math.sin(OMEGA * total + PSI) - math.sin(PSI)) / total
    assert metrics.fitness(traj) == pytest.approx(expected, rel=1e-12)


def test_power_ratio_and_efficiency(traj: Trajectory, coef: np.ndarray) -> None:
    P = exact_power(coef)
    P0 = PARAMS.f_max**2 / (6 * math.pi * PARAMS.eta) * (1 / PARAMS.R_b + 2 / PARAMS.R_f)
    m = metrics.stroke_metrics(traj, TRANSIENT)
    assert m["power"] == pytest.approx(P, rel=1e-5)
    assert m["power_ratio"] == pytest.approx(P / P0, rel=1e-5)
    eff = 6 * math.pi * PARAMS.eta * V**2 * (PARAMS.R_b + 2 * PARAMS.R_f) / P
    assert m["efficiency"] == pytest.approx(eff, rel=1e-4)


def test_force_dipole(traj: Trajectory, coef: np.ndarray) -> None:
    # F_1 = (c cos wt + f, e sin wt), r_1 - (r_2 + r_3)/2 = (-X, 0)
    c, f = coef[0, 2], coef[0, 4]
    X = X0 + DX * np.cos(OMEGA * T[:-1] + PHI)
    np.testing.assert_allclose(metrics.force_dipole(traj), -(c * np.cos(OMEGA * T[:-1]) + f) * X, rtol=1e-12)
    expected = -(f * X0 + c * DX * math.cos(PHI) / 2)
    assert metrics.dipole_mean(traj, TRANSIENT) == pytest.approx(expected, rel=1e-5)


def test_pusher_dipole_is_positive() -> None:
    """Flagella ahead of the body (+x) pushed forward, body pushed backward: extensile, p > 0."""
    coef = np.zeros((3, 5))
    coef[:, 4] = [-2.0, 1.0, 1.0]
    assert metrics.dipole_mean(synthetic(coef), TRANSIENT) == pytest.approx(2 * X0, rel=1e-5)


def test_stroke_distances_of_a_sinusoid_with_drift(traj: Trajectory) -> None:
    # x1' = V + A w cos(phase) < 0 for phase in (p0, 2 pi - p0): the backward excursion
    p0 = math.acos(-V / (A * OMEGA))
    d_recov = 2 * A * math.sin(p0) - V * (2 * math.pi - 2 * p0) / OMEGA
    d_power, d_recov_found = metrics.stroke_distances(traj, TRANSIENT)
    # sampled extrema miss the true ones by O((w dt)^2)
    assert d_recov_found == pytest.approx(d_recov, rel=2e-4)
    assert d_power == pytest.approx(d_recov + V * PERIOD, rel=2e-4)


def test_forward_backward_of_monotone_pieces() -> None:
    x = np.array([0.0, -1.0, -1.5, 1.0, 3.0, 2.0])
    assert metrics.forward_backward(x) == (4.5, 2.5)


def test_no_backward_motion_without_recovery(coef: np.ndarray) -> None:
    d_power, d_recov = metrics.stroke_distances(synthetic(coef, amplitude=0.5 * V / OMEGA), TRANSIENT)
    assert d_recov == 0.0
    assert d_power == pytest.approx(V * PERIOD, rel=1e-5)


def test_rejects_non_periodic_and_short_strokes(traj: Trajectory) -> None:
    still = dataclasses.replace(traj, positions=np.broadcast_to(traj.positions[:1], traj.positions.shape))
    with pytest.raises(metrics.NoStroke, match=rf"the swimmer stops \(arm amplitude 0 R_f after step {TRANSIENT}\)"):
        metrics.stroke_period(still, TRANSIENT)
    with pytest.raises(ValueError, match="found 1 whole stroke periods"):
        metrics.speed(traj, STEPS - round(1.9 * PERIOD / PARAMS.dt))
    with pytest.raises(ValueError, match="transient"):
        metrics.power(traj, STEPS)


FLOOR = metrics.MIN_SWING * PARAMS.R_f
#: The dx of a given swing of l12 = sqrt((X0 + dx cos)^2 + H^2): about 2 dx X0 / sqrt(X0^2 + H^2) for a small dx.
DX_PER_SWING = math.hypot(X0, H) / (2 * X0)


def swing(traj: Trajectory, start: int = TRANSIENT, stop: int | None = None) -> float:
    """Peak-to-peak swing of (l12 + l13)/2 over steps start..stop."""
    return float(np.ptp(traj.arm_lengths[start:stop, :2].mean(axis=1)))


def steps_of(time: float) -> int:
    return math.ceil(time / PARAMS.dt)


def stopped(metric: Callable[[Trajectory, int], object], traj: Trajectory) -> tuple[float, int]:
    """The arm amplitude and the step of the refusal 'the swimmer stops (arm amplitude X R_f after step N)'."""
    with pytest.raises(metrics.NoStroke) as refusal:
        metric(traj, TRANSIENT)
    found = re.fullmatch(
        r"the swimmer stops \(arm amplitude (\S+) R_f after step (\d+)\): no stroke", str(refusal.value))
    assert found, refusal.value
    return float(found[1]), int(found[2])


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_sustained_oscillation_is_a_stroke_only_above_the_floor(coef: np.ndarray, factor: float) -> None:
    traj = synthetic(coef, X=flagella_x(factor * FLOOR * DX_PER_SWING))
    assert swing(traj) == pytest.approx(factor * FLOOR, rel=0.01)
    if factor > 1:
        assert metrics.stroke_period(traj, TRANSIENT) == pytest.approx(PERIOD, rel=1e-6)
        assert math.isfinite(metrics.stroke_metrics(traj, TRANSIENT)["efficiency"])
    else:
        assert stopped(metrics.stroke_metrics, traj) == (float(f"{swing(traj):.2g}"), TRANSIENT)


@pytest.mark.parametrize("factor", [0.1, 10.0])
def test_a_decaying_oscillation_is_a_stroke_while_it_swings_above_the_floor(coef: np.ndarray, factor: float) -> None:
    """A swimmer spiralling into rest: its swing decays from ~4 R_f to factor x the floor at the end."""
    decay = T[-1] / math.log(DX / (factor * FLOOR * DX_PER_SWING))
    traj = synthetic(coef, X=flagella_x(DX * np.exp(-T / decay)))
    assert factor * FLOOR < swing(traj, -steps_of(PERIOD)) < factor * FLOOR * math.exp(PERIOD / decay)
    if factor > 1:  # a stroke, if not a steady one: as it decays, its crossings of the window's mean drift
        m = metrics.stroke_metrics(traj, TRANSIENT)
        assert m["period"] == pytest.approx(PERIOD, rel=0.05) and m["periods"] >= 5
        return
    amplitude, step = stopped(metrics.stroke_metrics, traj)
    below = STEPS - steps_of(decay * math.log(1 / factor))  # where the swing falls below the floor
    assert below - steps_of(PERIOD) <= step <= below + steps_of(PERIOD)
    assert swing(traj, step) < FLOOR < swing(traj, step - 1)
    assert factor * FLOOR < amplitude < factor * FLOOR * math.exp(1.1 * PERIOD / decay)  # over the last period


def test_an_oscillation_that_stops_dead_is_no_stroke(coef: np.ndarray) -> None:
    """Swinging by ~3 R_f after the transient, down to rest at step 2500 and still from there on: no crossings after."""
    stop = 2500
    traj = synthetic(coef, X=flagella_x(DX * np.clip(1 - T / T[stop], 0, None)))
    assert swing(traj, stop) < 1e-14 and swing(traj, TRANSIENT, stop) > 1  # still, to rounding
    assert stop - steps_of(PERIOD) <= stopped(metrics.speed, traj)[1] <= stop


def test_a_stroke_with_periods_that_barely_swing_is_no_regular_stroke(coef: np.ndarray) -> None:
    """A slow, small stroke with a step-to-step ripple: around each crossing the ripple crosses back and forth,
    so the window holds periods of a step or two that swing by less than the floor."""
    ripple = 0.4 * FLOOR * (-1.0) ** np.arange(STEPS + 1)
    traj = synthetic(coef, X=flagella_x(0.02) + ripple)
    assert swing(traj) > 30 * FLOOR
    with pytest.raises(metrics.NoStroke, match=r"the arms swing by .* R_f in the period after step \d+, less than "
                                               r"a stroke's 0.001 R_f: no regular stroke"):
        metrics.dipole_mean(traj, TRANSIENT)


def test_the_swimmer_at_rest_of_issue_34_has_no_stroke() -> None:
    """`biflag simulate --rb 7 --la=-4.05 --lb 8.97 --ca=-0.79` swims to rest by step 3000: every metric refuses."""
    traj = simulate(sign_policy(-4.05, 8.97, -0.79), Params(R_b=7), 13000)
    assert swing(traj, params.TRANSIENT) < 1e-10 and swing(traj, 0, 500) > 1
    for metric in (metrics.stroke_metrics, metrics.stroke_period, metrics.speed, metrics.power, metrics.efficiency,
                   metrics.dipole_mean, metrics.stroke_distances):
        with pytest.raises(metrics.NoStroke, match=r"the swimmer stops \(arm amplitude .* after step 3000\)"):
            metric(traj)


@pytest.fixture(scope="module")
def real() -> Trajectory:
    return simulate(sign_policy(-5, 8, 1.5), Params(R_b=5), 13000)


def test_real_stroke_is_consistent(real: Trajectory) -> None:
    m = metrics.stroke_metrics(real)
    assert {
        "rb", "steps", "dt", "period", "frequency", "speed", "fitness", "power", "power_ratio", "efficiency",
        "dipole_mean", "d_power", "d_recov",
    } <= m.keys()
    assert all(type(value) is (int if key in ("steps", "periods") else float) for key, value in m.items())
    assert (m["rb"], m["steps"], m["dt"]) == (5.0, 13000, real.params.dt)
    assert m["frequency"] == 1 / m["period"]
    assert m["d_power"] - m["d_recov"] == pytest.approx(m["speed"] * m["period"], rel=1e-9)
    assert m["d_power"] > m["d_recov"] > 0  # one step back, two steps forward
    assert m["power"] > 0
    p = real.params
    assert m["efficiency"] == pytest.approx(6 * math.pi * p.eta * m["speed"] ** 2 * p.radii.sum() / m["power"])
    assert m["power_ratio"] == pytest.approx(m["power"] / p.P0)
    # the training fitness includes the transient and partial periods, but T_T >> T
    assert m["fitness"] == pytest.approx(m["speed"], rel=0.1)


def test_real_stroke_is_periodic_with_the_found_period(real: Trajectory) -> None:
    """x1(t0 + nT) - x1(t0) = v nT for every t0 of a periodic stroke.

    The discrete sign switching makes single periods jitter by about a time step (up to
    2 % in one period's displacement); over n = 5 periods that is diluted five-fold.
    """
    m = metrics.stroke_metrics(real)
    t0 = real.time[params.TRANSIENT] + np.linspace(0, 5 * m["period"], 37)
    x0, x1 = np.interp([t0, t0 + 5 * m["period"]], real.time, real.positions[:, 0, 0])
    np.testing.assert_allclose((x1 - x0) / (5 * m["period"]), m["speed"], rtol=0.01)
    # and the power is the plain sample mean over those periods, to O(1/samples)
    vF = np.einsum("nbd,nbd->n", real.velocities, real.forces)
    n0 = params.TRANSIENT
    n_period = round(m["period"] / real.params.dt)
    assert m["power"] == pytest.approx(vF[n0 : n0 + 10 * n_period].mean(), rel=0.01)


def plain_crossings(traj: Trajectory, transient: int) -> np.ndarray | str:
    """The noise-free stroke detection as it was before the noise's floor and band (issue 34.1), written out: the
    upward crossings of the mean, or the refusal's words."""
    arms = traj.arm_lengths[transient:]
    signal = (arms[:, 0] + arms[:, 1]) / 2
    t = traj.time[transient:]
    level = signal.mean()
    i = np.flatnonzero((signal[:-1] < level) & (signal[1:] >= level))
    floor = metrics.MIN_SWING * traj.params.R_f
    rest = np.maximum.accumulate(signal[::-1])[::-1] - np.minimum.accumulate(signal[::-1])[::-1]
    still = int(np.argmax(rest < floor))
    longest = int(np.diff(i).max()) if len(i) >= 3 else len(signal) - 1
    if len(signal) - still > longest:
        return (f"the swimmer stops (arm amplitude {rest[-longest - 1]:.2g} R_f after step {transient + still}): "
                "no stroke")
    if len(i) < 3:
        return (f"found {max(len(i) - 1, 0)} whole stroke periods after a transient of {transient} steps, "
                "need at least 2: the stroke is not periodic or the trajectory is too short")
    swings = (np.maximum.reduceat(signal, i + 1) - np.minimum.reduceat(signal, i + 1))[:-1]
    if swings.min() < floor:
        k = int(swings.argmin())
        return (f"the arms swing by {swings[k]:.2g} R_f in the period after step {transient + i[k] + 1}, less than "
                f"a stroke's {floor:g} R_f: no regular stroke")
    return t[i] + (t[i + 1] - t[i]) * (level - signal[i]) / (signal[i + 1] - signal[i])


#: A ripple of +-0.2 R_f from step to step: without noise a stroke that chatters (periods of two steps, each
#: swinging by 0.4 R_f); under noise a flicker about the mean that the band (metrics.BAND) counts once.
RIPPLE = 0.2 * (-1.0) ** np.arange(STEPS + 1)

_SHIPPED = sorted(path.parent.name for path in (results.DATA / "runs").glob("rb*_seed0"))


def noise_free_cases() -> list[tuple[str, Trajectory, int]]:
    """Noise-free trajectories (name, trajectory, transient): shipped runs' best strokes, a swimmer at rest, a
    chattering stroke, swings above and below the floor."""
    coef = np.random.default_rng(7).normal(size=(3, 5))
    cases = [(f"{rb} {mode}", results.best_run(rb, mode).trajectory(), params.TRANSIENT)
             for rb, mode in ((3, "S"), (5, "S"), (8, "N")) if _SHIPPED]
    cases.append(("at rest", simulate(sign_policy(-4.05, 8.97, -0.79), Params(R_b=7), 13000), params.TRANSIENT))
    cases.append(("sign policy", simulate(sign_policy(-5, 8, 1.5), Params(R_b=5), 13000), params.TRANSIENT))
    cases.append(("chattering", synthetic(coef, X=flagella_x() + RIPPLE), TRANSIENT))
    for factor in (0.5, 2.0):
        cases.append((f"{factor} x floor", synthetic(coef, X=flagella_x(factor * FLOOR * DX_PER_SWING)), TRANSIENT))
    return cases


def test_without_noise_the_stroke_detection_is_the_plain_one_bit_for_bit() -> None:
    """At kT = 0 the noise's floor is 0 and its band too: every crossing, and every refusal's words, as before."""
    for name, traj, transient in noise_free_cases():
        expected = plain_crossings(traj, transient)
        if isinstance(expected, str):
            with pytest.raises(metrics.NoStroke) as refusal:
                metrics.stroke_crossings(traj, transient)
            assert str(refusal.value) == expected, name
        else:
            found = metrics.stroke_crossings(traj, transient)
            assert found.tobytes() == expected.tobytes(), name
    chattering = metrics.stroke_crossings(synthetic(np.zeros((3, 5)), X=flagella_x() + RIPPLE), TRANSIENT)
    assert np.diff(chattering).min() < 3 * PARAMS.dt  # the band is not applied without noise


def test_under_noise_a_flicker_about_the_mean_is_one_crossing() -> None:
    """The chattering stroke with thermal noise's parameters: its crossings are the stroke's, one a period."""
    traj = synthetic(np.zeros((3, 5)), X=flagella_x() + RIPPLE)
    noisy = dataclasses.replace(traj, params=Params(kT=0.01))
    assert metrics.stroke_period(noisy, TRANSIENT) == pytest.approx(PERIOD, rel=0.01)
    assert np.diff(metrics.stroke_crossings(noisy, TRANSIENT)) == pytest.approx(PERIOD, rel=0.03)


@pytest.mark.parametrize("kT", [4.1e-4, 0.01])
def test_the_swimmer_at_rest_of_issue_34_under_noise_has_no_stroke(kT: float) -> None:
    """At rest, the noise moves its arms by far more than MIN_SWING (its flicker was read as periods), but by less
    than NOISE_SWINGS times the noise's own displacement over a period: no stroke, in every realization."""
    for seed in range(6):
        traj = simulate(sign_policy(-4.05, 8.97, -0.79), Params(R_b=7, kT=kT), 13000, seed=seed)
        assert swing(traj, params.TRANSIENT) > 100 * FLOOR
        with pytest.raises(metrics.NoStroke, match=r"the swimmer stops \(arm amplitude \S+ R_f after step 3000, "
                                                   r"thermal jitter: less than 2 times the noise's displacement"):
            metrics.stroke_metrics(traj)


@pytest.mark.skipif(not _SHIPPED, reason="data/ holds no trained runs")
@pytest.mark.parametrize("rb, mode", [(5, "S"), (8, "N")])
def test_the_shipped_best_strokes_under_noise_are_strokes_of_their_own_period(rb: float, mode: str) -> None:
    """results.best_run at kT = 0.01 (a thermal step of 0.03 R_f), in several realizations: a stroke, and no period
    shorter than half the noise-free one (a flicker counted as a crossing would split a period in two)."""
    run = results.best_run(rb, mode)
    period = metrics.stroke_period(run.trajectory())
    for seed in range(6):
        traj = simulate(run.policy(), Params(R_b=rb, kT=0.01), params.ANALYSIS_STEPS, pos0=run.initial_positions(),
                        seed=seed)
        m = metrics.stroke_metrics(traj)
        assert all(math.isfinite(v) for v in m.values()) and m["periods"] >= 5, (seed, m)
        assert np.diff(metrics.stroke_crossings(traj, params.TRANSIENT)).min() > period / 2, seed
