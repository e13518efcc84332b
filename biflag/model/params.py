"""Validated swimmer parameters and the paper's mapping to physical units.

All quantities are in simulation units: lengths in R_f, forces in units where
f_max = 10, viscosity eta = 1 (paper Sec. 2). Every derived length is computed
from the primaries, never typed twice.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from biflag.model.hydro import stokes_mobility

#: The paper's Euler time step, in units of tau (`Params.dt_over_tau`'s default).
PAPER_DT_OVER_TAU = 0.026

#: The largest thermal step allowed, in units of R_f: one Euler-Maruyama step's thermal
#: displacement of a flagellum bead, sqrt(2 kT mu_f dt) per coordinate, may be at most 0.3 of
#: its radius (`Params.max_kT`; at the paper's dt, kT <= 0.865). The mobility and the arm forces
#: change over about R_f, so a step must stay small against it. The noise study's top level,
#: kT = 0.737 (1800 x room temperature, a thermal step of 0.28 R_f, where every learned stroke is
#: gone), is inside the bound, and there `analysis.noise.time_step_check` compares the answers at
#: dt, dt/2 and dt/4; the next quarter decade, 1.31, is checked by nothing and is outside. A finer
#: dt (`dt_over_tau`) keeps the paper's bound: its step is smaller, but nothing hotter has been
#: checked at any dt.
MAX_THERMAL_STEP = 0.3

#: The largest body radius, in units of R_f. The paper studies R_b = 3..8, and a stroke's period grows with the
#: arms, whose lengths grow as R_b: the learned strokes last about 100 R_b steps (230 to 270 at R_b 3, 790 to 860
#: at 8). At 20 R_f that is some 2000 steps: five strokes in the training window (TRAINING_STEPS), one and a half in
#: the analysis' transient; past about 33 R_f the steps after the transient may no longer hold the three crossings
#: of two whole periods that the metrics need. The notebooks' pictures (grids and windows sized for the paper's
#: swimmers) hold the swimmer up to 20 R_f too.
MAX_RB = 20.0


@dataclass(frozen=True)
class Bound:
    """The values one parameter may take: above `low` (or equal to it, if `closed`) and at most `high`."""

    low: float
    high: float = math.inf
    closed: bool = False
    why: str = ""  # where a limit comes from, for the error message

    def admits(self, value: float) -> bool:
        return (value >= self.low if self.closed else value > self.low) and value <= self.high

    def __str__(self) -> str:
        if self.low == 0:
            low = "be non-negative" if self.closed else "be positive"
        else:
            low = f"{'be at least' if self.closed else 'exceed'} {shown_limit(self.low, up=True)}"
        high = f" and {'' if low.startswith('be') else 'be '}at most {shown_limit(self.high, up=False)}" \
            if self.high < math.inf else ""
        return low + high + (f" ({self.why})" if self.why else "")


def shown_limit(x: float, up: bool) -> str:
    """x to 4 significant digits, rounded towards the allowed side (up for a lower limit), so that it is allowed;
    as it is where rounding would leave the float range (0, inf, nan, subnormal)."""
    if not math.isfinite(x) or abs(x) < 1e-300:
        return f"{x:.4g}"
    scale = 10.0 ** (math.floor(math.log10(abs(x))) - 3)
    return f"{(math.ceil if up else math.floor)(x / scale) * scale:.4g}"


@dataclass(frozen=True)
class Params:
    """Primary parameters of the three-bead biflagellate swimmer.

    Attributes:
        R_b: body bead radius (the paper uses 3..8; any R_b above 8/3 R_f is accepted, up to MAX_RB R_f: below
            8/3 the body-flagellum arm's range [l_bf_min, l_bf_max] is empty).
        R_f: flagellum bead radius.
        eta: fluid viscosity.
        f_max: bound on every active arm force, |f^a| <= f_max.
        k: spring constant of the restoring forces.
        dt_over_tau: Euler time step in units of tau.
        kT: thermal energy in units of f_max R_f (0: no thermal noise, the paper's model;
            room temperature is about 4.1e-4 with the paper's units, see `Units.kT`;
            at most `max_kT`).
    """

    R_b: float = 5.0
    R_f: float = 1.0
    eta: float = 1.0
    f_max: float = 10.0
    k: float = 10.0
    dt_over_tau: float = PAPER_DT_OVER_TAU
    kT: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"parameter {f.name} must be a finite number, got {value!r}")
        for name in ("R_f", "eta", "f_max", "k", "dt_over_tau"):  # first those the others' bounds depend on
            self._check(name, Bound(0.0))
        self._check("R_b", Bound(8 / 3 * self.R_f, MAX_RB * self.R_f,
                                 why="8/3 R_f: below it the body-flagellum arm's range [R_b + 3 R_f, 5/2 R_b - R_f] "
                                     f"is empty; {MAX_RB:g} R_f: the largest whose strokes the windows hold"))
        at = (f"the paper's dt_over_tau {PAPER_DT_OVER_TAU:g}; a finer step allows no more: nothing hotter has been "
              "checked" if self.dt_over_tau <= PAPER_DT_OVER_TAU else
              f"this dt; a smaller dt_over_tau, down to the paper's {PAPER_DT_OVER_TAU:g}, allows more")
        self._check("kT", Bound(0.0, self.max_kT, closed=True,
                                why=f"where one step's thermal displacement of a flagellum bead, sqrt(2 kT mu_f dt), "
                                    f"reaches {MAX_THERMAL_STEP:g} R_f at {at}"))

    def _check(self, name: str, bound: Bound) -> None:
        """ValueError naming the field, its value and its allowed range unless the bound admits it."""
        if not bound.admits(getattr(self, name)):
            raise ValueError(f"parameter {name} must {bound}, got {getattr(self, name)!r}")

    # -- time --------------------------------------------------------------
    @property
    def tau(self) -> float:
        """Time for a flagellum bead dragged with f_max to move one diameter."""
        return 12 * math.pi * self.eta * self.R_f**2 / self.f_max

    @property
    def dt(self) -> float:
        return self.dt_over_tau * self.tau

    @property
    def thermal_energy(self) -> float:
        """kT in simulation units of energy."""
        return self.kT * self.f_max * self.R_f

    @property
    def mu_f(self) -> float:
        """Stokes mobility of a lone flagellum bead, 1/(6 pi eta R_f)."""
        return stokes_mobility(self.R_f, self.eta)

    @property
    def thermal_step(self) -> float:
        """Std of one step's thermal displacement of a lone flagellum bead per coordinate, sqrt(2 kT mu_f dt)."""
        return math.sqrt(2 * self.thermal_energy * self.mu_f * self.dt)

    @property
    def max_kT(self) -> float:
        """The largest kT allowed: the one whose `thermal_step` is MAX_THERMAL_STEP R_f at this dt, or at the
        paper's if this one is finer (see MAX_THERMAL_STEP).

        With tau = 12 pi eta R_f^2 / f_max, sqrt(2 kT f_max R_f mu_f dt) = 2 R_f sqrt(kT dt_over_tau),
        so the bound is MAX_THERMAL_STEP^2 / 4 / dt_over_tau (no product that could leave the float range).
        """
        return MAX_THERMAL_STEP**2 / 4 / max(self.dt_over_tau, PAPER_DT_OVER_TAU)

    @property
    def v0(self) -> float:
        """Speed of a lone flagellum bead dragged with f_max."""
        return self.f_max * self.mu_f

    # -- geometry ----------------------------------------------------------
    @property
    def L_f(self) -> float:
        """Effective flagellum length."""
        return 3 * self.R_b

    @property
    def l_bf_min(self) -> float:
        return self.R_b + 3 * self.R_f

    @property
    def l_bf_max(self) -> float:
        return self.R_b - self.R_f + self.L_f / 2

    @property
    def l_ff_min(self) -> float:
        return 4 * self.R_f

    @property
    def l_ff_max(self) -> float:
        return self.L_f

    @property
    def radii(self) -> np.ndarray:
        """Bead radii (body, flagellum 2, flagellum 3)."""
        return np.array([self.R_b, self.R_f, self.R_f])

    @property
    def arm_limits(self) -> np.ndarray:
        """(l_min, l_max) of arms 12, 13, 23, shape (3, 2)."""
        return np.array(
            [[self.l_bf_min, self.l_bf_max], [self.l_bf_min, self.l_bf_max], [self.l_ff_min, self.l_ff_max]]
        )

    @property
    def P0(self) -> float:
        """Power of three non-interacting beads each dragged with f_max."""
        return self.f_max**2 * sum(stokes_mobility(r, self.eta) for r in self.radii)

    def initial_positions(self, jitter: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
        """The paper's initial shape, plus Gaussian jitter of std `jitter` on every x, y coordinate.

        Body at the origin, flagella at x = sqrt(l12_0^2 - (l_ff_min/2)^2), y = +-l_ff_min/2
        with l12_0 = (l_bf_min + l_bf_max)/2. Returns shape (3, 2).
        """
        l12_0 = (self.l_bf_min + self.l_bf_max) / 2
        x = math.sqrt(l12_0**2 - (self.l_ff_min / 2) ** 2)
        pos = np.array([[0.0, 0.0], [x, self.l_ff_min / 2], [x, -self.l_ff_min / 2]])
        if jitter > 0:
            if rng is None:
                raise ValueError("jitter > 0 needs a seeded numpy Generator (rng)")
            pos = pos + rng.normal(0.0, jitter, size=pos.shape)
        return pos


# -- the protocol (paper Sec. 3 and 4): every module takes these from here ----

#: Euler steps of one fitness evaluation in training (the paper's N_t = 10^4).
TRAINING_STEPS = 10_000

#: Steps discarded before any stroke average. A few stroke periods (T is about 560
#: steps for the R_b = 5 sign-policy stroke).
TRANSIENT = 3000

#: Steps of an analysis simulation: the transient, then the training length.
ANALYSIS_STEPS = TRANSIENT + TRAINING_STEPS

#: Default std of the start-position jitter, in units of R_f. The paper says only
#: "small" noise on the initial positions; 0.1 R_f is 1 % of a typical arm length: it
#: breaks the mirror symmetry of the initial shape (so the N swimmer must learn to
#: synchronise) without moving the initial shape out of the arms' free range.
DEFAULT_JITTER = 0.1

#: The largest jitter a training run takes, in units of R_f. The flagella start 2 R_f apart
#: (surface to surface), and their distance moves by sqrt(2) times the jitter (std): at 0.25 R_f
#: an overlapping start is a 5.7-sigma draw, never met in a run's thousands of generations; at
#: 0.5 R_f it is a 2.8-sigma one, met within a few hundred, and the run would fail there again
#: on every resume.
MAX_JITTER = 0.25


def thermal_kicks(entropy: list[int], steps: int) -> np.ndarray:
    """Standard normals (steps, 6) of one thermal realization, a pure function of `entropy` and `steps`.

    Drawn from Philox, numpy's counter-based generator, keyed by
    SeedSequence([THERMAL_STREAM, *entropy]): the same entropy gives the same bits on
    any machine, whatever else is drawn, and the tag keeps these numbers apart from the
    start-position jitter drawn from the same seeds.
    """
    return np.random.Generator(np.random.Philox(np.random.SeedSequence([THERMAL_STREAM, *entropy]))).standard_normal(
        (steps, 6))


#: Tag of the thermal random streams ("thermal" in ASCII).
THERMAL_STREAM = 0x7468_6572_6D61_6C


@dataclass(frozen=True)
class Units:
    """The paper's mapping of simulation units to SI (Sec. 4.1).

    R_b = 5 R_f is mapped to a 5 um Chlamydomonas body (so R_f = 1 um), f_max to
    10 pN and eta to 1e-3 Pa s; this gives tau = 0.00377 s and v0 = 530 um/s.
    """

    length_m: float = 1e-6  # one R_f
    force_N: float = 1e-12  # f_max = 10 simulation units = 10 pN
    viscosity_Pa_s: float = 1e-3

    @property
    def time_s(self) -> float:
        """One simulation time unit in seconds (eta L^2 / F)."""
        return self.viscosity_Pa_s * self.length_m**2 / self.force_N

    def seconds(self, t: float) -> float:
        return t * self.time_s

    def hertz(self, f: float) -> float:
        return f / self.time_s

    def micrometres(self, x: float) -> float:
        return x * self.length_m * 1e6

    def um_per_s(self, v: float) -> float:
        return v * self.length_m / self.time_s * 1e6

    def kT(self, kelvin: float, f_max: float = 10.0) -> float:
        """Thermal energy k_B T at this temperature in units of f_max R_f (`Params.kT`); 300 K: ~4.1e-4."""
        return BOLTZMANN_J_PER_K * kelvin / (f_max * self.force_N * self.length_m)

    def kelvin(self, kT: float, f_max: float = 10.0) -> float:
        """The temperature whose k_B T is kT f_max R_f (the inverse of `kT`)."""
        return kT * f_max * self.force_N * self.length_m / BOLTZMANN_J_PER_K


#: Boltzmann's constant (exact in the SI since 2019).
BOLTZMANN_J_PER_K = 1.380649e-23

#: Room temperature, 300 K, as `Params.kT` with the paper's units.
ROOM_KT = Units().kT(300.0)
