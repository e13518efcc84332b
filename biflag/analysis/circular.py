"""The equivalent circular stroke (paper Sec. "Comparison to circular flagella-bead motion", fig. cmp).

A simulated stroke is reduced to one whole period after the transient: the path of
flagellum bead 2 relative to the body, r_2 - r_1, its signed enclosed area A
(shoelace; A > 0 is counter-clockwise with x to the right and y up) and the radius
R_c = sqrt(|A| / pi). The equivalent circular stroke moves bead 2 uniformly around a
circle of radius R_c and centre c = (c_x, c_y), with the stroke's period, and bead 3
on the mirror image y -> -y (synchronous, counter-rotating flagella):

    r_2 - r_1 = c + R_c (cos s w t, sin s w t),    u_2 = s R_c w (-sin s w t, cos s w t),

w = 2 pi / T, s = +1 (bead 2 counter-clockwise) or -1 (clockwise), u_3 the mirror
image of u_2. The paper's eq. (vcirc) writes v_2 - v_1 = (R_c cos wt, R_c w sin wt):
its x component lacks the factor w and it is not the derivative of one circle; we use
the kinematics above, which are. The body velocity and the forces follow from the
force-free condition (`biflag.model.prescribed`). The sense s is the one that swims forward
(+x), found by solving s = +1 and, if that swims backwards, s = -1 (reversing the
stroke exactly reverses the body's motion). For the upper circle (c_y > 0) it has been
s = +1 in every geometry tried (R_b = 3, 5, 8; centres in front of and behind the body):
bead 2 sweeps backwards on the side of its circle far from the swimming axis (the power
stroke) and forwards close to it (the recovery stroke), as in the R_b = 5 sign-policy stroke.

The centre is fixed by two of the RL stroke's shape measures. (i) The mean
flagellum-flagellum distance: l23 = 2 |c_y + R_c sin wt|, whose time average is exactly
2 c_y whenever |c_y| >= R_c; otherwise the flagella beads would pass through each other,
so with non-overlapping beads no root-finding is needed and c_y = <l23> / 2. (ii) The
minimum body-flagellum distance: min_t |r_2 - r_1| = |c| - R_c, so |c| = min l12 + R_c
and c_x = +sqrt(|c|^2 - c_y^2), the flagella in front of the body.

The RL stroke is measured in the lab axes: this assumes the swimmer keeps its swimming
axis along x, which holds for mirror-symmetric strokes (mode S, the sign policy).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from biflag.model.metrics import forward_backward, speed, stroke_crossings, stroke_distances, stroke_period
from biflag.model.params import TRANSIENT, Params, shown_limit
from biflag.model.prescribed import DEFAULT_SAMPLES, PrescribedStroke
from biflag.model.trajectory import Trajectory

#: The smallest circle radius, in units of R_f. The body's displacement per period, of order R_c^2, is what is
#: left of the beads' motions of order R_c, so its rounding error grows as R_c shrinks: at 1e-3 R_f the speed
#: is exact to a few 1e-12 (relative), at 1e-10 R_f it is off by 3e-5, and at 5e-324 R_f the body does not move.
MIN_RADIUS = 1e-3

#: The least net displacement per period, as a fraction of the body's motion back and forth (d_power + d_recov).
#: The net is what is left of that motion, and the trapezoid's sums round it by a few 1e-16 of it (measured,
#: reversing the stroke: 1e-16 to 6e-16 at 256 to 4096 samples), so that a net of 1e-10 of it is exact to 1e-5.
#: A circle far from the body moves it less and less (the net falls as 1/distance^2, the back and forth does not):
#: a circle of R_c = 1 at 10^6 R_f nets 2e-12 of it, at 7e153 R_f rounding only (a "speed" of 5e-17).
MIN_NET = 1e-10


def enclosed_area(path: np.ndarray) -> float:
    """Signed area enclosed by a closed path (n, 2) by the shoelace formula; positive if counter-clockwise.

    The path is closed by its last-to-first segment (a repeated first point adds nothing).
    """
    x, y = np.asarray(path, dtype=float).T
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) / 2)


def mirrored(rel: np.ndarray) -> np.ndarray:
    """Beads 2 and 3 (nt, 2, 2) from bead 2's (nt, 2): bead 3 is its mirror image y -> -y."""
    return np.stack([rel, rel * np.array([1.0, -1.0])], axis=1)


def _check_circle(params: Params, radius: float, center: tuple[float, float], period: float) -> None:
    """Raise ValueError naming the problem unless the circular stroke is well defined and no beads overlap."""
    if not (math.isfinite(radius) and radius >= MIN_RADIUS * params.R_f):
        raise ValueError(f"circle radius must be a finite number of at least {MIN_RADIUS:g} R_f (a smaller circle's "
                         f"speed, of order R_c^2, is lost to rounding), got {radius}")
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"stroke period must be a finite positive number, got {period}")
    if len(center) != 2 or not all(math.isfinite(c) for c in center):
        raise ValueError(f"circle centre must be two finite numbers (c_x, c_y), got {center}")
    body_gap = abs(math.hypot(*center) - radius)
    if body_gap < params.R_b + params.R_f:
        raise ValueError(
            f"body and flagellum beads overlap: the circle comes within {body_gap:.4g} of the body centre, "
            f"less than R_b + R_f = {params.R_b + params.R_f:.4g}"
        )
    if abs(center[1]) - radius < params.R_f:
        raise ValueError(
            f"flagella beads overlap: the circle comes within {abs(center[1]) - radius:.4g} of the mirror axis y = 0, "
            f"less than R_f = {params.R_f:.4g}"
        )


def circle_kinematics(
    params: Params, radius: float, center: tuple[float, float], period: float, sense: int = 1
) -> PrescribedStroke:
    """The circular stroke: bead 2 on the circle (sense +1 counter-clockwise, -1 clockwise), bead 3 its mirror image."""
    _check_circle(params, radius, center, period)
    if sense not in (1, -1):
        raise ValueError(f"rotation sense must be +1 (counter-clockwise) or -1 (clockwise), got {sense}")
    omega = sense * 2 * math.pi / period
    c = np.asarray(center, dtype=float)

    def position(t: np.ndarray) -> np.ndarray:
        return mirrored(c + radius * np.stack([np.cos(omega * t), np.sin(omega * t)], axis=-1))

    def velocity(t: np.ndarray) -> np.ndarray:
        return mirrored(radius * omega * np.stack([-np.sin(omega * t), np.cos(omega * t)], axis=-1))

    return PrescribedStroke(position, velocity, period, params.radii, params.eta)


def circle_center(params: Params, radius: float, mean_l23: float, min_l12: float) -> tuple[float, float]:
    """Centre (c_x, c_y) of bead 2's circle giving these mean l23 and minimum l12 (see the module docstring)."""
    cy = mean_l23 / 2
    if cy - radius < params.R_f:
        raise ValueError(
            f"flagella beads overlap: a mean l23 of {mean_l23:.4g} puts the circles of radius {radius:.4g} "
            f"within {cy - radius:.4g} of the mirror axis, less than R_f = {params.R_f:.4g}"
        )
    if min_l12 < params.R_b + params.R_f:
        raise ValueError(
            f"body and flagellum beads overlap: min l12 = {min_l12:.4g} < R_b + R_f = {params.R_b + params.R_f:.4g}"
        )
    if min_l12 + radius < cy:
        raise ValueError(
            f"no circle centre: min l12 + R_c = {min_l12 + radius:.4g} is less than half the mean l23 = {cy:.4g}"
        )
    return math.sqrt((min_l12 + radius) ** 2 - cy**2), cy


def _circular(
    params: Params, radius: float, center: tuple[float, float], period: float, samples: int
) -> tuple[dict, PrescribedStroke]:
    """`circular_stroke` for any parameters, and the forward-swimming PrescribedStroke itself."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 4:
        raise ValueError(f"samples must be an integer >= 4, got {samples!r}")
    for sense in (1, -1):
        stroke = circle_kinematics(params, radius, center, period, sense)
        _, x1 = stroke.body_displacement(samples)
        if x1[-1, 0] >= 0:
            break
    d_power, d_recov = forward_backward(x1[:, 0])
    if not abs(float(x1[-1, 0])) >= MIN_NET * (d_power + d_recov):
        raise ValueError(f"this stroke moves the body by {float(x1[-1, 0]):.3g} per period, less than {MIN_NET:g} "
                         f"of its {d_power + d_recov:.3g} back and forth, too near its rounding to be a speed: "
                         "give a circle nearer the body")
    speed = float(x1[-1, 0]) / period  # the displacement per period does not depend on the period
    if not abs(speed) >= sys.float_info.min:
        raise ValueError(f"this stroke does not move the body at a speed a float can hold (speed {speed!r}): "
                         "give a shorter period")
    if not abs(speed) < params.v0:
        raise ValueError(f"this stroke would swim at {speed:.4g}, not below v0 = {params.v0:.4g} (a lone flagellum "
                         "bead dragged with f_max, which no swimmer outruns): give a period longer than "
                         f"{shown_limit(abs(float(x1[-1, 0])) / params.v0, up=True)}")
    return {
        "rb": float(params.R_b),
        "radius": float(radius),
        "center": [float(c) for c in center],
        "period": float(period),
        "frequency": 1 / float(period),
        "sense": sense,
        "area": sense * math.pi * radius**2,
        "mean_l23": 2 * abs(float(center[1])),
        "min_l12": abs(math.hypot(*center) - radius),
        "speed": speed,
        "d_power": d_power,
        "d_recov": d_recov,
    }, stroke


def circular_stroke(
    rb: float, radius: float, center: tuple[float, float], period: float, samples: int = DEFAULT_SAMPLES
) -> dict:
    """Speed and forward/backward distances per period of the circular stroke that swims forward.

    Args:
        rb: body radius R_b (the other parameters are the paper's, `Params(R_b=rb)`).
        radius: circle radius R_c of the flagella beads.
        center: centre (c_x, c_y) of bead 2's circle relative to the body; bead 3 circles (c_x, -c_y).
        period: stroke period T.
        samples: time samples per period.

    Returns plain floats in simulation units: speed (v_c = <v_1x>), d_power, d_recov,
    and the stroke's radius, center, period, frequency, sense (+1: bead 2 counter-clockwise),
    signed area of bead 2's circle, mean_l23 and min_l12. Raises ValueError naming the
    problem for a radius below MIN_RADIUS R_f, a non-positive period, overlapping beads, a
    net displacement lost to rounding (`MIN_NET`), a stroke too slow for a float, or one so fast
    that it would outrun v0 (`Params.v0`).
    """
    return _circular(Params(R_b=rb), float(radius), tuple(float(c) for c in center), float(period), samples)[0]


def stroke_path(traj: Trajectory, transient: int = TRANSIENT) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) and positions of beads 2, 3 relative to the body (n, 2, 2) over the first whole period.

    The period runs between the first two crossings of `metrics.stroke_crossings`, its
    end points interpolated linearly like the metrics' position signals.
    """
    c = stroke_crossings(traj, transient)[:2]
    t = traj.time
    times = np.concatenate([c[:1], t[(t > c[0]) & (t < c[1])], c[1:]])
    rel = (traj.positions[:, 1:] - traj.positions[:, :1]).reshape(len(t), 4)
    return times, np.column_stack([np.interp(times, t, col) for col in rel.T]).reshape(-1, 2, 2)


def compare(traj: Trajectory, transient: int = TRANSIENT, samples: int = DEFAULT_SAMPLES) -> dict:
    """The simulated (RL) stroke against its equivalent circular stroke, as in the paper's fig. cmp.

    Returns 'rl': the stroke's signed area A of bead 2's path, sense (sign of A), radius
    R_c, center, mean_l23, min_l12 (over one period), period, frequency, speed, d_power
    and d_recov (`biflag.model.metrics`, over all whole periods after the transient);
    'circular': `circular_stroke` of R_c, that centre and period; and the closed paths
    'rl_path' (n, 2, 2) and 'circle_path' (samples + 1, 2, 2) of beads 2, 3 relative to the body.
    ValueError for a stroke whose R_c is below MIN_RADIUS R_f (a stroke that encloses no area).
    """
    times, rel = stroke_path(traj, transient)
    area = enclosed_area(rel[:, 0])
    radius = math.sqrt(abs(area) / math.pi)
    if radius < MIN_RADIUS * traj.params.R_f:
        raise ValueError(f"the stroke encloses (almost) no area ({area:.3g}; a circle of radius {radius:.3g}): "
                         f"it has no equivalent circular stroke (R_c >= {MIN_RADIUS:g} R_f)")
    l23 = np.linalg.norm(rel[:, 0] - rel[:, 1], axis=-1)
    mean_l23 = float(np.sum((l23[1:] + l23[:-1]) * np.diff(times)) / 2 / (times[-1] - times[0]))
    min_l12 = float(np.linalg.norm(rel[:, 0], axis=-1).min())
    center = circle_center(traj.params, radius, mean_l23, min_l12)
    period = stroke_period(traj, transient)
    d_power, d_recov = stroke_distances(traj, transient)
    circular, stroke = _circular(traj.params, radius, center, period, samples)
    t = np.arange(samples + 1) * (period / samples)
    return {
        "rl": {
            "rb": float(traj.params.R_b),
            "area": area,
            "sense": int(np.sign(area)),
            "radius": radius,
            "center": list(center),
            "mean_l23": mean_l23,
            "min_l12": min_l12,
            "period": period,
            "frequency": 1 / period,
            "speed": speed(traj, transient),
            "d_power": d_power,
            "d_recov": d_recov,
        },
        "circular": circular,
        "rl_path": rel,
        "circle_path": stroke.position(t),
    }
