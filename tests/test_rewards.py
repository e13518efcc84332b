"""Rewards from the kernel's integrals: the paper's speed bit for bit, efficiency and the dipole penalty."""

import math
import re

import numpy as np
import pytest

from biflag.model import metrics, rewards
from biflag.model.kernel import population_integrals, simulate
from biflag.model.params import TRANSIENT, Params
from biflag.model.policies import sign_policy
from biflag.model.rewards import Integrals
from biflag.model.trajectory import Trajectory
from biflag.training.runfiles import RunSpec

P = Params(R_b=5.0)


def _integrals(**values):
    """Integrals with these values; a tapered one not given is its plain one (so every field has one shape)."""
    plain = {**dict(displacement=[1.0], lateral=[0.0], work=[1.0], dipole=[0.0]), **values}
    tapered = {f"tapered_{k}": plain[k] for k in ("displacement", "work", "dipole")}
    return Integrals(P, 1000, **{k: np.asarray(v, dtype=float) for k, v in {**tapered, **plain}.items()})


def test_speed_is_the_papers_fitness_bit_for_bit():
    pos0 = P.initial_positions(0.1, np.random.default_rng(1))
    w = population_integrals([sign_policy(-5.0, 8.0, 1.5)], P, pos0, 4000)
    traj = simulate(sign_policy(-5.0, 8.0, 1.5), P, 4000, pos0=pos0)
    assert rewards.fitness("speed", w)[0] == (traj.positions[-1, 0, 0] - pos0[0, 0]) / (4000 * P.dt)
    assert metrics.fitness(traj, 4000) == rewards.fitness("speed", w)[0]


def test_efficiency_is_the_lighthill_formula_and_punishes_swimming_backwards():
    w = _integrals(displacement=[20.0, -20.0], work=[3.0, 3.0], dipole=[0.0, 0.0], lateral=[0.0, 0.0])
    v, power = 20.0 / w.duration, 3.0 / w.duration
    assert v > 0.003  # above the speed floor: the plain formula
    expected = 6 * math.pi * P.eta * v**2 * P.radii.sum() / power
    found = rewards.fitness("efficiency", w)
    assert found[0] == pytest.approx(expected, rel=1e-14)
    assert found[1] < -expected  # backwards: negative, and below the floor too
    idle = _integrals(displacement=[0.0], work=[0.0])
    assert rewards.fitness("efficiency", idle, {"min_speed": 0.0})[0] == 0.0  # not NaN, which would break NEAT


def test_efficiency_below_the_speed_floor_is_penalized_linearly():
    """The one-shot drift (v ~ 0.001, high 'efficiency' from tiny forces) must score below any real stroke."""
    T = _integrals().duration
    drift = _integrals(displacement=[0.001 * T], work=[2.6e-3 * T])  # ~5 % "efficient", but hardly moving
    plain = rewards.fitness("efficiency", drift, {"min_speed": 0.0})[0]
    assert plain > 0.01
    penalized = rewards.fitness("efficiency", drift)[0]
    assert penalized == pytest.approx(plain - 100.0 * (0.003 - 0.001), rel=1e-12) and penalized < 0


def test_window_efficiency_of_a_periodic_stroke_is_the_stroke_metric():
    """After the transient, the training window's efficiency tends to the stroke metric's.

    The window is not a whole number of periods. Its displacement is off by at most the
    body's forward excursion within a period (d_power) at either end, so its speed by
    2 d_power / (v T_T) relatively and v^2 by twice that; the mean power is off by at
    most one period's worth, 1 / periods.
    """
    full = simulate(sign_policy(-5.0, 8.0, 1.5), P, TRANSIENT + 30_000)
    m = metrics.stroke_metrics(full)
    n0 = TRANSIENT
    settled = Trajectory(P, full.positions[n0:], full.velocities[n0:], full.forces[n0:], full.active[n0:])
    window = metrics.fitness(settled, 30_000, reward="efficiency")
    tolerance = 4 * m["d_power"] / (m["speed"] * 30_000 * P.dt) + 1 / m["periods"]
    assert tolerance < 0.25  # a test that can still fail
    assert window == pytest.approx(m["efficiency"], rel=tolerance)
    assert metrics.fitness(settled, 30_000, reward="efficiency") != metrics.fitness(settled, 30_000)


def test_a_recorded_trajectorys_power_and_dipole_are_the_kernels_step_by_step():
    """Summed in the kernel's order (one after the other), the recorded steps' power and dipole give its work and
    dipole integrals bit for bit: one formula for both."""
    pos0 = P.initial_positions(0.1, np.random.default_rng(2))
    w = population_integrals([sign_policy(-5.0, 8.0, 1.5)], P, pos0, 3000)
    traj = simulate(sign_policy(-5.0, 8.0, 1.5), P, 3000, pos0=pos0)
    F, v, r = (rewards.by_coordinate(a[:3000]) for a in (traj.forces, traj.velocities, traj.positions))
    assert np.cumsum(rewards.step_power(F, v))[-1] * P.dt == w.work[0]
    assert np.cumsum(rewards.step_dipole(F, r))[-1] * P.dt == w.dipole[0]
    assert np.array_equal(rewards.step_dipole(F, r), metrics.force_dipole(traj))


def test_stroke_efficiency_over_the_window_is_the_strokes_the_plain_window_is_not():
    """From the initial shape, transient included: the tapered window gives the strokes' efficiency after the
    transient (stroke metrics of later steps) to 1e-3. The taper leaks 1 / (pi k (k^2 - 1)) ~ 1.5e-4 of a periodic
    signal's swing into its mean for k ~ 13 strokes in the window, and the body's speed and the power swing by a
    few times their means within a stroke. The plain window efficiency, which the transient inflates, misses it."""
    full = simulate(sign_policy(-5.0, 8.0, 1.5), P, TRANSIENT + 10_000)
    m = metrics.stroke_metrics(full)
    w = Integrals.of_trajectory(full, 10_000)
    assert m["periods"] >= 13
    assert rewards.fitness("stroke-efficiency", w)[0] == pytest.approx(m["efficiency"], rel=1e-3)
    assert w.tapered_speed[0] == pytest.approx(m["speed"], rel=1e-3)
    assert abs(rewards.fitness("efficiency", w)[0] / m["efficiency"] - 1) > 0.05


def test_stroke_efficiency_floor_holds_for_the_plain_and_the_tapered_speed():
    """The one-shot drift timed into the window's middle: tapered speed at the floor, plain speed well below it."""
    T = _integrals().duration
    drift = _integrals(displacement=[0.0018 * T], tapered_displacement=[0.0031 * T], work=[0.0158 * T])  # ~8 %
    stroke = _integrals(displacement=[0.011 * T], tapered_displacement=[0.010 * T], work=[0.3 * T])
    plain = rewards.fitness("stroke-efficiency", drift, {"min_speed": 0.0})[0]
    assert plain > 0.05  # "efficient", hardly moving
    assert rewards.fitness("stroke-efficiency", drift)[0] == pytest.approx(-100 * (0.003 - 0.0018), rel=1e-12)
    assert rewards.fitness("stroke-efficiency", drift)[0] < 0 < rewards.fitness("stroke-efficiency", stroke)[0]
    slow_middle = _integrals(displacement=[0.004 * T], tapered_displacement=[0.002 * T], work=[1e-4 * T])
    assert rewards.fitness("stroke-efficiency", slow_middle)[0] == pytest.approx(-100 * (0.003 - 0.002), rel=1e-12)


def test_below_the_stroke_efficiency_floor_only_speed_counts():
    """The one-shot deformation that won R_b = 3 (plain speed 0.0014, tapered 0.0022, 'efficiency' 20 %) scores below
    any swimmer at the floor, and below the floor the faster of two swimmers wins whatever their power."""
    T = _integrals().duration
    one_shot = _integrals(displacement=[0.00137 * T], tapered_displacement=[0.0022 * T], work=[0.00226 * T])
    assert rewards.fitness("stroke-efficiency", one_shot, {"min_speed": 0.0})[0] > 0.1
    assert rewards.fitness("stroke-efficiency", one_shot)[0] == pytest.approx(-100 * (0.003 - 0.00137), rel=1e-12)
    slow = _integrals(displacement=[0.001 * T, 0.002 * T], tapered_displacement=[0.001 * T, 0.002 * T],
                      work=[1e-6 * T, 10.0 * T])
    cheap, costly = rewards.fitness("stroke-efficiency", slow)
    assert cheap < costly < 0


def test_dipole_penalty_only_above_the_bound_and_linear_in_the_excess():
    T = _integrals().duration
    w = _integrals(displacement=[T, T, T], dipole=[1.0 * T, 3.0 * T, 5.0 * T], work=[1, 1, 1], lateral=[0, 0, 0])
    f = rewards.fitness("speed-dipole", w, {"dipole_max": 1.0, "penalty": 0.5})
    np.testing.assert_allclose(f, [1.0, 0.0, -1.0])


def test_stroke_dipole_penalty_reads_the_tapered_dipole():
    T = _integrals().duration
    w = _integrals(displacement=[T, T], dipole=[-5.0 * T, 5.0 * T], tapered_dipole=[3.0 * T, -3.0 * T], work=[1, 1],
                   lateral=[0, 0])
    f = rewards.fitness("speed-stroke-dipole", w, {"dipole_max": 1.0, "penalty": 0.5})
    np.testing.assert_allclose(f, [0.0, 1.0])


def test_taper_is_a_unit_mean_hann_window():
    for steps in (2, 7, 10_000):
        w = rewards.taper(steps)
        assert w.shape == (steps,) and w.min() >= 0 and w.mean() == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(w, w[::-1], atol=1e-12)  # symmetric
        assert w[0] < 5 / steps**2 and not w.flags.writeable  # 2 sin^2(pi / 2n) ~ pi^2 / (2 n^2) at the ends


@pytest.mark.parametrize("strokes", [6.3, 7.5, 11.8])
def test_taper_hides_where_the_window_cuts_a_periodic_dipole(strokes):
    """A periodic p with mean 1 and swing 50: the plain window mean moves with the cut, the tapered one hardly.

    A sinusoid's leakage into the Hann-weighted mean is |sin(pi k)| / (pi k |k^2 - 1|)
    of its amplitude for k cycles in the window (the Hann window's transform), a bound
    for every phase; the plain mean's is |sin(pi k)| / (pi k).
    """
    n = 10_000
    t = (np.arange(n) + 0.5) / n
    worst_plain = worst_tapered = 0.0
    for phase in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        p = 1.0 + 50.0 * np.sin(2 * np.pi * strokes * t + phase)
        worst_plain = max(worst_plain, abs(p.mean() - 1.0))
        worst_tapered = max(worst_tapered, abs((rewards.taper(n) * p).mean() - 1.0))
    k = strokes
    bound = 50.0 * abs(math.sin(math.pi * k)) / (math.pi * k * (k * k - 1))
    assert worst_tapered <= bound * 1.01 + 1e-9
    assert worst_plain > 20 * worst_tapered and worst_plain > 0.5


@pytest.mark.parametrize("name, args, message", [
    ("nope", {}, "unknown reward"), ("speed", {"x": 1.0}, "takes no parameters"),
    ("speed-dipole", {}, "needs dipole_max"), ("speed-dipole", {"dipole_max": float("inf")}, "finite"),
    ("speed-dipole", {"dipole_max": 1.0, "bogus": 2.0}, "takes"),
])
def test_bad_rewards_are_named(name, args, message):
    with pytest.raises(ValueError, match=message):
        rewards.fitness(name, _integrals(), args)


def test_a_new_reward_is_one_registered_function():
    @rewards.reward("test-lazy")
    def lazy(w: Integrals, cost: float) -> np.ndarray:
        return w.speed - cost * w.mean_power

    try:
        w = _integrals()
        assert rewards.fitness("test-lazy", w, {"cost": 0.0})[0] == rewards.fitness("speed", w)[0]
        assert rewards.fitness("test-lazy", w, {"cost": 1.0})[0] < rewards.fitness("speed", w)[0]
    finally:
        del rewards.REWARDS["test-lazy"]


def test_toward_is_the_bodys_displacement_along_the_light_over_the_window():
    """toward with d = +x is the paper's speed bit for bit; with d = +y the lateral speed; any d, the projection,
    the same from the kernel's sums and from a recorded trajectory."""
    policy, pos0 = sign_policy(-5.0, 8.0, 1.5), P.initial_positions(0.3, np.random.default_rng(4))
    angle = 2.0
    light = np.array([[1.0, 0.0], [0.0, 1.0], [math.cos(angle), math.sin(angle)]])
    w = population_integrals([policy] * 3, P, pos0, 3000, light=light)
    toward = rewards.fitness("toward", w)
    assert toward[0] == rewards.fitness("speed", w)[0]
    assert toward[1] == w.lateral[1] / w.duration
    traj = simulate(policy, P, 3000, pos0=pos0)
    shift = traj.positions[-1, 0] - traj.positions[0, 0]
    assert toward[2] == pytest.approx(shift @ light[2] / w.duration, rel=1e-14)
    assert shift @ light[2] < -1.0  # a swimmer going along +x moves away from a light at 115 degrees
    recorded = Integrals.of_trajectory(traj, 3000, light=light[2])
    assert rewards.fitness("toward", recorded)[0] == pytest.approx(toward[2], rel=1e-14)
    with pytest.raises(ValueError, match="needs its direction"):
        rewards.fitness("toward", population_integrals([policy], P, pos0, 10))


@pytest.mark.parametrize("name, args, key, words", [
    ("speed-dipole", {"dipole_max": -1e300}, "dipole_max", r"at least -1e\+06 and at most 1e\+06 \(far beyond"),
    ("speed-dipole", {"dipole_max": math.nextafter(rewards.MAX_REWARD_ARGUMENT, math.inf)}, "dipole_max",
     r"at least -1e\+06 and at most 1e\+06"),
    ("speed-stroke-dipole", {"dipole_max": 0.0, "penalty": -0.01}, "penalty",
     r"non-negative and at most 1e\+06 \(a negative penalty rewards what it penalises\)"),
    ("efficiency", {"penalty": 1e7}, "penalty", r"non-negative and at most 1e\+06"),
    ("stroke-efficiency", {"min_speed": -1e-9}, "min_speed", r"non-negative and at most 0\.5305 \(a speed"),
    ("efficiency", {"min_speed": math.nextafter(P.v0, math.inf)}, "min_speed", r"non-negative and at most 0\.5305"),
])
def test_a_reward_parameter_beyond_its_bound_is_refused_naming_the_bound(name, args, key, words):
    """Issue 34.10: --dipole-max=-1e300 made a fitness of 1e298, whose square (a generation's std) overflowed at
    generation 0, after the run's folder was made. Refused when the run is specified, with the bound."""
    message = rf"^reward parameter {key} must be {words}.*, got {re.escape(repr(args[key]))}$"
    with pytest.raises(ValueError, match=message):
        rewards.check_reward(name, args)
    with pytest.raises(ValueError, match=message):
        RunSpec(rb=5.0, mode="S", seed=0, reward=name, reward_args=args)


def test_every_reward_parameter_at_its_bounds_is_admitted_and_its_fitness_and_square_are_finite():
    """The bounds themselves are admitted (typing back the message's limit works), and at them every fitness of a
    stroke-sized integral, and its square, is a float: a generation's mean and std stay finite."""
    w = _integrals(displacement=[20.0, -20.0], work=[3.0, 3.0], dipole=[5e3, -5e3], lateral=[0.0, 0.0])
    top = rewards.MAX_REWARD_ARGUMENT
    for name, args in [("speed-dipole", {"dipole_max": -top, "penalty": top}),
                       ("speed-stroke-dipole", {"dipole_max": top, "penalty": 0.0}),
                       ("efficiency", {"min_speed": P.v0, "penalty": top}),
                       ("stroke-efficiency", {"min_speed": 0.0, "penalty": top}),
                       ("stroke-efficiency", {"min_speed": 0.5305, "penalty": 0.0})]:
        rewards.check_reward(name, args)
        f = rewards.fitness(name, w, args)
        assert np.all(np.isfinite(f)) and np.all(np.isfinite(f**2)) and np.isfinite(np.std(f)), (name, args, f)


@pytest.mark.parametrize("argv, words", [
    (["--reward", "speed-dipole", "--dipole-max=-1e300"], "dipole_max must be at least -1e+06 and at most 1e+06"),
    (["--reward", "efficiency", "--reward-arg", "penalty=-1"], "penalty must be non-negative and at most 1e+06"),
    (["--reward", "stroke-efficiency", "--reward-arg", "min_speed=1"], "min_speed must be non-negative and at most"),
])
def test_train_refuses_a_reward_parameter_beyond_its_bound_in_one_line_writing_nothing(tmp_path, capsys, argv, words):
    from biflag.cli import main

    out = tmp_path / "new" / "deep"
    assert main(["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "2", "--population", "20",
                 "--steps", "300", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"biflag: error: reward parameter {words}") and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())
