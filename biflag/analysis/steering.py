"""Steering: how fast the paper's analytic policy, made asymmetric, turns (docs/steering.md).

The measurement that sets the steering task's window (issue 36): the sign policy with
f13's threshold offset from f12's, or f13's amplitude scaled, turns the swimmer; its
turning rate says how many steps a U-turn takes. `python -m biflag.analysis.steering`
prints the table of docs/steering.md.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from neat.activations import tanh_activation
from neat.aggregations import sum_aggregation
from neat.nn import FeedForwardNetwork

from biflag.model import sensors
from biflag.model.kernel import simulate
from biflag.model.params import TRANSIENT, Params
from biflag.model.policies import Policy, compile_genome, compile_network
from biflag.model.reference import evolved_genomes
from biflag.model.trajectory import Trajectory
from biflag.training.protocol import generation_fitness
from biflag.training.runfiles import RunSpec

#: The analytic policy (l_a, l_b, c_a) per R_b: the paper's at R_b 5 (Sec. 4.4); at R_b 8 (where the paper's
#: does not stroke) the one fitted to the noise-free N best (REPRODUCTION.md, the analytic policy fitted).
SIGN = {5.0: (-5.0, 8.0, 1.5), 8.0: (-4.23, 12.59, 1.18)}
#: The response of the network's tanh nodes that stand for a sign: saturated 0.05 R_f from the switching line.
STEEP = 100.0


def asymmetric_sign_policy(l_a: float, l_b: float, c_a: float, offset: float = 0.0, scale: float = 1.0) -> Policy:
    """The sign policy in mode N with each flagellum switching on its own arm, f13's threshold moved by `offset`
    (R_f) and its amplitude scaled by `scale` (0 < scale < 1): f12 = -sign(l23 - c_a l12 - l_a),
    f13 = -scale sign(l23 - c_a l13 - l_a - offset), f23 = sign(l12 - l_b), in units of f_max.

    Built as a neat-python network of steep tanh nodes (the kernel's sign policy has f12 = f13).
    """
    def node(key: int, bias: float, links: list[tuple[int, float]]) -> tuple:
        return key, tanh_activation, sum_aggregation, STEEP * bias, STEEP, links  # tanh(2.5 (b + r sum))

    if not 0 < scale <= 1:
        raise ValueError(f"scale must be in (0, 1], got {scale}")
    l12, l13, l23 = -1, -2, -3
    f13 = 1 if scale == 1 else 3  # scaled: f13 = tanh(2.5 w h) = +-scale for h = +-1, one more node of response 1
    evals = [node(0, l_a, [(l23, -1.0), (l12, c_a)]), node(f13, l_a + offset, [(l23, -1.0), (l13, c_a)]),
             node(2, -l_b, [(l12, 1.0)])]
    if scale < 1:
        evals.append((1, tanh_activation, sum_aggregation, 0.0, 1.0, [(3, math.atanh(scale) / 2.5)]))
    return compile_network(FeedForwardNetwork([l12, l13, l23], [0, 1, 2], evals), "N")


def heading(traj: Trajectory) -> np.ndarray:
    """The unwrapped angle (rad) of the axis a = (r2 + r3)/2 - r1 at every recorded position (the sensor's axis)."""
    a = (traj.positions[:, 1] + traj.positions[:, 2]) / 2 - traj.positions[:, 0]
    return np.unwrap(np.arctan2(a[:, 1], a[:, 0]))


def turning(rb: float, policy: Policy, steps: int = 40_000) -> dict[str, float]:
    """The swimmer's mean turning rate (rad per unit time) and net speed after the transient, and the steps a
    U-turn (pi) takes at that rate."""
    traj = simulate(policy, Params(R_b=rb), TRANSIENT + steps)
    theta, x = heading(traj)[TRANSIENT:], traj.positions[TRANSIENT:, 0]
    duration = steps * traj.params.dt
    rate = (theta[-1] - theta[0]) / duration
    speed = float(np.hypot(*(x[-1] - x[0]))) / duration
    return {"rate": rate, "speed": speed, "u_turn_steps": math.pi / abs(rate) / traj.params.dt if rate else math.inf}


#: The variants measured: f13's threshold offsets (R_f) and amplitude scales.
OFFSETS = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0)
SCALES = (0.9, 0.8, 0.7, 0.5, 0.3)


def survey(rbs: tuple[float, ...] = (5.0, 8.0), steps: int = 40_000) -> list[dict[str, float]]:
    """`turning` of the symmetric sign policy and of each asymmetric variant at each R_b, with the speed relative
    to the symmetric one's."""
    rows = []
    for rb in rbs:
        straight = turning(rb, asymmetric_sign_policy(*SIGN[rb]), steps)
        for offset, scale in [(0.0, 1.0), *((o, 1.0) for o in OFFSETS), *((0.0, s) for s in SCALES)]:
            t = turning(rb, asymmetric_sign_policy(*SIGN[rb], offset=offset, scale=scale), steps)
            rows.append({"rb": rb, "offset": offset, "scale": scale, **t,
                         "relative_speed": t["speed"] / straight["speed"]})
    return rows


def generation_cost(rb: float = 5.0, steps: int = 5000, directions: int = 4, population: int = 100,
                    repeats: int = 3) -> float:
    """Seconds per swimmer-step of a steering generation's evaluation on one thread: random 5-input N networks
    after 40 generations of NEAT (hidden nodes, more than a run's first generations have), the fastest of
    `repeats` (after one that compiles)."""
    genomes, config = evolved_genomes("N", 40, seed=7, inputs=sensors.inputs("direction"))
    policies = [compile_genome(genomes[i % len(genomes)], config, "N") for i in range(population)]
    spec = RunSpec(rb=rb, mode="N", seed=0, steps=steps, population=population, reward="toward", sense="direction",
                   directions=directions)
    generation_fitness(policies, spec, 0, threads=1)
    best = math.inf
    for generation in range(1, repeats + 1):
        t0 = time.perf_counter()
        generation_fitness(policies, spec, generation, threads=1)
        best = min(best, time.perf_counter() - t0)
    return best / (steps * directions * population)


def main() -> None:
    """Print the survey as docs/steering.md's table, and the cost of a swimmer-step in a steering generation."""
    print("| R_b | f13 offset | f13 scale | turn (deg / unit) | speed / straight | U-turn (steps) |")
    print("|---|---|---|---|---|---|")
    for r in survey():
        print(f"| {r['rb']:g} | {r['offset']:g} | {r['scale']:g} | {math.degrees(r['rate']):.3f} | "
              f"{r['relative_speed']:.2f} | {r['u_turn_steps']:.3g} |", flush=True)
    print(f"\none swimmer-step of a steering generation, one thread: {generation_cost() * 1e9:.0f} ns")


if __name__ == "__main__":
    sys.exit(main())
