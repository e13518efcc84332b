"""The best run's stroke of every (R_b, mode), beside its analytic and circular counterparts; and the analytic
policy's speed optimum, computed once per input (CMA-ES is the slow part of `make paper`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from biflag._jit import source_digest
from biflag.analysis import circular, gaits, policy_maps
from biflag.data import results
from biflag.model.metrics import stroke_metrics
from biflag.model.params import Params
from biflag.storage import read_json, write_json

#: The paper's l_a, l_b, c_a (its fig. policy, R_b = 5): where the speed optimum starts unless told otherwise.
PAPER_START = (-5.0, 8.0, 1.5)

#: The numbers `speed_optimum` keeps of a `policy_maps.OptimisedAnalytic`.
OPTIMUM = ("l_a", "l_b", "c_a", "speed")


def speed_optimum(rb: float, start: tuple[float, float, float] = PAPER_START, evaluations: int = 480,
                  cache: Path | None = None) -> dict[str, float]:
    """The analytic policy of maximum speed at R_b (`policy_maps.optimise_analytic` from `start`, by default the
    paper's values): its OPTIMUM numbers. The one speed optimum: the explorers, the rewards study and the report
    ask it.

    Kept in `cache` (None: not kept) in a file named by a hash of the inputs and of biflag's sources (any change
    to the package recomputes, as its compiled-code cache does). A file that does not hold exactly these inputs
    and a float for each number (unreadable, another version's, edited) is recomputed and rewritten, never
    trusted.
    """
    key = {"function": "optimise_analytic", "sources": source_digest(), "rb": float(rb),
           "start": [float(x) for x in start], "evaluations": int(evaluations)}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    path = None if cache is None else Path(cache) / f"optimum_{digest}.json"
    if path is not None and path.exists():
        try:
            stored = read_json(path)
            if stored["key"] == key and all(isinstance(stored[k], float) for k in OPTIMUM):
                return {k: stored[k] for k in OPTIMUM}
        except (ValueError, KeyError, TypeError):
            pass  # recomputed below
    opt = policy_maps.optimise_analytic(Params(R_b=rb), start=start, evaluations=evaluations)
    found = {k: float(getattr(opt, k)) for k in OPTIMUM}
    if path is not None:
        write_json(path, {"key": key, **found})
    return found


def best_strokes(data: Path, rbs: list[float] | None = None, evaluations: int = 480, cache: Path | None = None
                 ) -> list[dict]:
    """One row per (R_b, mode) in data/ (or of `rbs`): the best run's stroke and its analytic and circular
    counterparts: the fit (l_a, l_b, c_a, agreements) and the CMA-ES optimum (opt_l_a, ... started from the
    S fit, `evaluations` of them; `speed_optimum`, kept in `cache`)."""
    rows, optimised = [], {}
    keys = [k for k in results.available(data) if rbs is None or k[0] in rbs]
    # S before N: the analytic optimum of each R_b starts from the fit to the S network
    for rb, mode in sorted(keys, key=lambda key: (key[0], key[1] != "S")):
        run = results.best_run(rb, mode, data)
        traj = run.trajectory()
        params = Params(R_b=rb)
        fit = policy_maps.fit_analytic(run.policy(), params, pos0=run.initial_positions())
        if rb not in optimised:
            optimised[rb] = speed_optimum(rb, (fit.l_a, fit.l_b, fit.c_a), evaluations, cache)
        opt = optimised[rb]
        g = gaits.Gait.from_trajectory(traj)
        rows.append({
            "rb": rb, "mode": mode, "seed": run.spec.seed, **stroke_metrics(traj), **gaits.physical(g.metrics),
            "l_a": fit.l_a, "l_b": fit.l_b, "c_a": fit.c_a, "agreement_f12": fit.agreement_f12,
            "agreement_f23": fit.agreement_f23, "network_speed": fit.speed, "fitted_speed": fit.fitted_speed,
            "opt_l_a": opt["l_a"], "opt_l_b": opt["l_b"], "opt_c_a": opt["c_a"], "optimised_speed": opt["speed"],
            "circular_speed": circular.compare(traj)["circular"]["speed"], "asymmetry": max(g.symmetry.values()),
        })
    return rows
