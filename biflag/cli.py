"""Command line: `biflag simulate | circular | train | sweep | bench`.

Bad input ends with exit status 2 and a one-line message, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import shlex
import sys
import time
import warnings
from pathlib import Path

# Only the standard library at import time: what else loads (numpy, numba, Dask) loads inside main's try, so
# that a Ctrl-C while it loads is one line too.

KT_HELP = "thermal energy kT / (f_max R_f) (default 0: no thermal noise; 300 K is about 4.1e-4)"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2, like every other bad input
        self.exit(2, f"biflag: error: {message}\n")


def number(text: str) -> float:
    """A number given on the command line; -0 is 0 (so that it prints, and is written to spec.json, as 0)."""
    return float(text) + 0.0


def _plain_zeros(values: dict) -> dict:
    """values with every float -0 made 0 (a stroke without backward motion has d_recov -0, say)."""
    return {k: v + 0.0 if isinstance(v, float) else v for k, v in values.items()}


def _policy_from_args(args: argparse.Namespace):
    """The policy to simulate and the sensor it reads (None: the arm lengths alone)."""
    from biflag.model import sensors
    from biflag.model.policies import compile_genome, load_config, sign_policy
    from biflag.storage import load_genome, read_json

    if args.policy == "sign":
        return sign_policy(args.la, args.lb, args.ca), None
    if args.genome is None:
        raise ValueError("--policy genome needs --genome PATH")
    record = read_json(args.genome)
    if not isinstance(record, dict):
        raise ValueError(f"{args.genome}: not a genome record")
    mode = args.mode or record.get("mode")
    if mode is None:
        raise ValueError(f"{args.genome} does not say its mode: pass --mode S or --mode N")
    if mode not in ("S", "N"):
        raise ValueError(f"{args.genome}: mode must be 'S' or 'N', got {mode!r}")
    trained_rb = record.get("rb")
    if trained_rb is not None and (isinstance(trained_rb, bool) or not isinstance(trained_rb, (int, float))):
        raise ValueError(f"{args.genome}: rb must be a number (the R_b it was trained at), got {trained_rb!r}")
    if args.rb is None:
        args.rb = 5.0 if trained_rb is None else trained_rb  # the body size the genome was trained for
    elif trained_rb is not None and float(args.rb) != float(trained_rb) and not args.any_rb:
        raise ValueError(f"{args.genome} was trained at R_b = {trained_rb:g}, not --rb {args.rb:g}; "
                         "pass --any-rb to run it at another body size")
    sense = record.get("sense")  # a steering run's genome reads its sensor too
    try:
        inputs = None if sense is None else sensors.inputs(sense)
    except ValueError as exc:
        raise ValueError(f"{args.genome}: {exc}") from None
    try:
        return compile_genome(load_genome(args.genome), load_config(mode, inputs=inputs), mode), sense
    except (KeyError, AttributeError, TypeError) as exc:
        raise ValueError(f"{args.genome}: not a valid {mode} network ({exc!r})") from exc


def _simulate(args: argparse.Namespace) -> None:
    from biflag.model.kernel import simulate
    from biflag.model.metrics import stroke_metrics
    from biflag.model.params import Params, Units
    from biflag.training.runfiles import MAX_STEPS

    if not (math.isfinite(args.jitter) and args.jitter >= 0):
        raise ValueError(f"--jitter must be a finite non-negative number, got {args.jitter}")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
    if args.steps > MAX_STEPS:
        raise ValueError(f"--steps must be at most {MAX_STEPS} (every step is recorded), got {args.steps}")
    policy, sense = _policy_from_args(args)
    if args.light is not None and sense is None:
        raise ValueError("--light is what a sensed genome (of biflag train --sense) sees; this policy senses nothing")
    if args.light is not None and not math.isfinite(args.light):
        raise ValueError(f"--light must be a finite angle in degrees, got {args.light}")
    params = Params(R_b=5.0 if args.rb is None else args.rb, kT=args.kT)
    angle = math.radians(args.light or 0.0)
    traj = simulate(policy, params, args.steps, jitter=args.jitter, seed=args.seed, sensor=sense,
                    light=None if sense is None else (math.cos(angle), math.sin(angle)))
    m = _plain_zeros(stroke_metrics(traj))
    if args.json:
        print(json.dumps({**m, "kT": params.kT, "seed": args.seed}))
        return
    u = Units()
    rows = [
        ("R_b / R_f", f"{m['rb']:g}"),
        ("kT / (f_max R_f)", f"{params.kT:g}  ({u.kelvin(params.kT):.4g} K), seed {args.seed}"),
        ("steps x dt", f"{m['steps']} x {m['dt']:.5g}"),
        ("stroke period T", f"{m['period']:.4g}  ({u.seconds(m['period']) * 1e3:.3g} ms)"),
        ("stroke frequency", f"{m['frequency']:.4g}  ({u.hertz(m['frequency']):.3g} 1/s)"),
        ("stroke-averaged speed v", f"{m['speed']:.5g}  ({u.um_per_s(m['speed']):.3g} um/s)"),
        ("fitness (x1(T)-x1(0))/T", f"{m['fitness']:.5g}"),
        ("power P", f"{m['power']:.5g}"),
        ("P / P0", f"{m['power_ratio']:.4f}"),
        ("efficiency", f"{m['efficiency'] * 100:.4f} %"),
        ("mean force dipole p", f"{m['dipole_mean']:.4g}  ({'pusher' if m['dipole_mean'] > 0 else 'puller'})"),
        ("d_power / d_recov", f"{m['d_power']:.4g} / {m['d_recov']:.4g}"),
    ]
    width = max(len(k) for k, _ in rows)
    print("\n".join(f"{k:<{width}}  {v}" for k, v in rows))


def _circular(args: argparse.Namespace) -> None:
    import numpy as np

    from biflag.analysis.circular import circular_stroke
    from biflag.model.params import Units

    with np.errstate(over="raise", invalid="raise", divide="raise"):
        try:
            result = _plain_zeros(circular_stroke(args.rb, args.radius, tuple(args.center), args.period))
        except FloatingPointError as exc:
            raise ValueError(f"this stroke leaves the floating-point range ({exc}): give a circle near the body "
                             "and a moderate period") from exc
    if args.json:
        print(json.dumps(result))
        return
    u = Units()
    cx, cy = args.center
    print(f"circular stroke R_c = {args.radius:g}, centre ({cx:g}, {cy:g}), T = {args.period:g}")
    print(f"speed v_c          {result['speed']:.5g}  ({u.um_per_s(result['speed']):.3g} um/s)")
    print(f"d_power / d_recov  {result['d_power']:.4g} / {result['d_recov']:.4g}")


def _reward_args(args: argparse.Namespace) -> dict[str, float]:
    """The reward's parameters from --reward-arg NAME=VALUE (repeatable) and --dipole-max; each at most once."""
    given: list[tuple[str, str, float]] = []  # (name, as the command line gave it, value)
    for item in args.reward_arg:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--reward-arg {item!r}: write NAME=VALUE")
        try:
            given.append((key, f"--reward-arg {item}", number(value)))
        except ValueError:
            raise ValueError(f"--reward-arg {item!r}: VALUE must be a number") from None
    if args.dipole_max is not None:
        given.append(("dipole_max", f"--dipole-max {args.dipole_max:g}", args.dipole_max))
    options: dict[str, str] = {}
    for key, option, _ in given:
        if key in options:
            raise ValueError(f"the reward parameter {key} is given twice ({options[key]}, {option}): give it once")
        options[key] = option
    return {key: value for key, _, value in given}


def _run_fields(args: argparse.Namespace) -> dict:
    """The RunSpec fields that train and sweep share, from their common options."""
    reward = args.reward or ("speed" if args.sense is None else "toward")  # --sense implies the steering reward
    return dict(generations=args.generations, population=args.population, steps=args.steps, jitter=args.jitter,
                reward=reward, reward_args=_reward_args(args), kT=args.kT, realizations=args.realizations,
                sense=args.sense, directions=args.directions)


def _check_out(out: str) -> Path:
    """--out as a folder that exists and can be written into (ValueError otherwise)."""
    from biflag.storage import check_writable_folder

    if not out.strip():
        raise ValueError("--out must name a folder")
    check_writable_folder(Path(out), "--out")
    return Path(out)


def _train(args: argparse.Namespace) -> None:
    from biflag.training.runfiles import RunSpec
    from biflag.training.trainer import check_resumable, train

    spec = RunSpec(rb=args.rb, mode=args.mode, seed=args.seed, **_run_fields(args))
    _check_out(args.out)
    args.folder = Path(args.out) / spec.name  # for the message of a Ctrl-C (`_continue`)
    if args.resume:
        check_resumable(spec, Path(args.out))
    folder = train(spec, Path(args.out), resume=args.resume, threads=args.threads)
    print(folder)


def _sweep(args: argparse.Namespace) -> None:
    from biflag.analysis.convergence import summary_table
    from biflag.storage import check_writable_folder
    from biflag.training.runfiles import read_metadata
    from biflag.training.sweep import connect, record_timing, run_sweep, sweep_specs

    specs = sweep_specs(args.rb, args.mode, args.seeds, **_run_fields(args))
    _check_out(args.out)
    started = [s.name for s in specs if (Path(args.out) / s.name).exists()]
    if args.record and started:
        raise ValueError(f"--record times a sweep from scratch, but {args.out} already holds {started[0]}")
    if args.record:
        if args.record.is_dir() or not args.record.name:
            raise ValueError(f"--record {args.record}: a folder, not a file")
        check_writable_folder(args.record.parent, "--record")
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)  # a lost scheduler: one line, from run_sweep
    t0 = time.perf_counter()
    with connect(args.scheduler) as client:
        rows = run_sweep(specs, Path(args.out), client)
        if args.record:
            record_timing(args.record, specs, rows, time.perf_counter() - t0, client)
    print(summary_table(rows))
    if ended := [s.name for s in specs if "ended_early" in read_metadata(Path(args.out) / s.name)]:
        print(f"Ended early, as neat-python could not carry them on (their metadata.json says why): {', '.join(ended)}")


def _bench(args: argparse.Namespace) -> None:
    from biflag.bench import format_report, run_bench

    report = run_bench()
    print(json.dumps(report) if args.json else format_report(report))


def build_parser() -> argparse.ArgumentParser:
    from biflag.model.params import ANALYSIS_STEPS, DEFAULT_JITTER, TRAINING_STEPS
    from biflag.training.runfiles import DIRECTIONS

    parser = _Parser(prog="biflag", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate one swimmer and print its stroke metrics")
    sim.add_argument("--rb", type=number, default=None,
                     help="body radius in units of R_f (default 5, or the genome's own)")
    sim.add_argument("--policy", choices=["sign", "genome"], default="sign")
    sim.add_argument("--la", type=number, default=-5.0, help="sign policy: l_a")
    sim.add_argument("--lb", type=number, default=8.0, help="sign policy: l_b")
    sim.add_argument("--ca", type=number, default=1.5, help="sign policy: c_a")
    sim.add_argument("--genome", type=Path, help="genome JSON written by biflag train")
    sim.add_argument("--mode", choices=["S", "N"], help="genome's scheme (default: read from the file)")
    sim.add_argument("--any-rb", action="store_true", help="allow --rb to differ from the genome's own R_b")
    sim.add_argument("--steps", type=int, default=ANALYSIS_STEPS)
    sim.add_argument("--jitter", type=number, default=0.0, help="std of start-position jitter, units of R_f")
    sim.add_argument("--seed", type=int, default=0, help="seed of the start jitter and of the thermal noise")
    sim.add_argument("--kT", type=number, default=0.0, help=KT_HELP)
    sim.add_argument("--light", type=number, default=None, metavar="DEG",
                     help="a sensed genome's light: the direction toward it, degrees from the x axis (default 0)")
    sim.add_argument("--json", action="store_true", help="print one JSON object (simulation units)")
    sim.set_defaults(run=_simulate)

    circ = sub.add_parser("circular", help="speed of a prescribed circular flagella stroke (paper Sec. 4.5)")
    circ.add_argument("--rb", type=number, default=5.0)
    circ.add_argument("--radius", type=number, required=True, help="circle radius R_c")
    circ.add_argument("--center", type=number, nargs=2, required=True, metavar=("CX", "CY"),
                      help="centre of the upper flagellum's circle relative to the body (lower one mirrored)")
    circ.add_argument("--period", type=number, required=True, help="stroke period T")
    circ.add_argument("--json", action="store_true")
    circ.set_defaults(run=_circular)

    run_args = argparse.ArgumentParser(add_help=False)
    run_args.add_argument("--generations", type=int, default=2000)
    run_args.add_argument("--population", type=int, default=100)
    run_args.add_argument("--steps", type=int, default=TRAINING_STEPS, help="Euler steps per fitness evaluation")
    run_args.add_argument("--jitter", type=number, default=DEFAULT_JITTER,
                          help="std of each generation's start-position jitter, units of R_f")
    run_args.add_argument("--reward", default=None,
                          help="training reward, a name in biflag.model.rewards (default speed; with --sense toward)")
    run_args.add_argument("--reward-arg", action="append", default=[], metavar="NAME=VALUE",
                          help="a parameter of the reward (repeatable)")
    run_args.add_argument("--dipole-max", type=number, default=None,
                          help="speed-dipole and speed-stroke-dipole rewards: the largest mean force dipole "
                               "without penalty")
    run_args.add_argument("--kT", type=number, default=0.0, help=KT_HELP)
    run_args.add_argument("--realizations", type=int, default=1, metavar="K",
                          help="with --kT: thermal realizations per generation, shared by the population; the "
                               "fitness is their mean (default 1)")
    run_args.add_argument("--sense", default=None, metavar="SENSOR",
                          help="the steering task (docs/steering.md): the networks also read this sensor "
                               "(direction: the light's), scored by the reward toward over light directions; mode N")
    run_args.add_argument("--directions", type=int, default=DIRECTIONS, metavar="K",
                          help=f"with --sense: light directions per generation, shared by the population, evenly "
                               f"spaced; the fitness is their mean (default {DIRECTIONS})")
    run_args.add_argument("--out", default="runs", help="parent folder of run folders")

    tr = sub.add_parser("train", parents=[run_args], help="one NEAT training run")
    tr.add_argument("--rb", type=number, required=True)
    tr.add_argument("--mode", required=True, help="S (symmetric) or N (non-symmetric)")
    tr.add_argument("--seed", type=int, required=True)
    tr.add_argument("--resume", action="store_true", help="continue the run in --out")
    tr.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    tr.set_defaults(run=_train)

    sw = sub.add_parser("sweep", parents=[run_args], help="many runs through Dask distributed")
    sw.add_argument("--rb", type=number, nargs="+", required=True)
    sw.add_argument("--mode", nargs="+", default=["S", "N"])
    sw.add_argument("--seeds", type=int, default=20, help="seeds 0..SEEDS-1 for each (R_b, mode)")
    sw.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    sw.add_argument("--record", type=Path, default=None,
                    help="write the sweep's wall time and runs to this JSON file (needs a fresh --out)")
    sw.set_defaults(run=_sweep)

    be = sub.add_parser("bench", help="compiled kernel against the plain reference")
    be.add_argument("--json", action="store_true")
    be.set_defaults(run=_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = argparse.Namespace(command=argv[0] if argv else None)  # until parsed: what a Ctrl-C's line needs
    try:
        args = build_parser().parse_args(argv)
        return _run(args)
    except KeyboardInterrupt:  # at any moment, while the libraries load too
        return _fail(f"interrupted{_continue(args, argv)}", 130)


def _run(args: argparse.Namespace) -> int:
    """Run the command; a refusal or failure is one line and exit status 2."""
    from biflag.storage import describe_os_error
    from biflag.training.trainer import RunError, interrupts_between_compiles

    try:
        with warnings.catch_warnings(), interrupts_between_compiles():
            warnings.filterwarnings("error", category=RuntimeWarning, module=r"(biflag|numpy)\b")  # into the line
            args.run(args)
    except RuntimeWarning as exc:
        return _fail(f"a number out of floating-point range ({exc}): give sensible values")
    except (ValueError, RunError, FloatingPointError, RuntimeError) as exc:
        return _fail(str(exc))
    except ArithmeticError as exc:  # e.g. math.sqrt of an R_b near the float range
        return _fail(f"a number out of floating-point range ({type(exc).__name__}: {exc}): give sensible values")
    except OSError as exc:  # a full disk, an unwritable folder: atomic writes lose nothing
        return _fail(describe_os_error(exc))
    except MemoryError:
        return _fail("out of memory: ask for fewer steps or a smaller population")
    return 0


def _continue(args: argparse.Namespace, argv: list[str]) -> str:
    """What to type to go on after a Ctrl-C (train and sweep), as the end of the message."""
    if args.command == "train":
        folder = getattr(args, "folder", None)
        if folder is None or not (folder / "spec.json").exists():
            return f"; nothing was written: to start the run, type {shlex.join(['biflag', *argv])}"
        return ("; the files written so far are whole: to continue the run, type "
                + shlex.join(["biflag", *argv, *([] if args.resume else ["--resume"])]))
    if args.command == "sweep":  # resumed by the same command, less --record (a resumed sweep's time is no sweep's)
        kept, drop_next = [], False
        for item in argv:
            option = item.split("=", 1)[0]
            if drop_next:
                drop_next = False
            elif len(option) > 4 and "--record".startswith(option):  # --record FILE, --record=FILE, abbreviated
                drop_next = "=" not in item
            else:
                kept.append(item)
        return f"; the runs' files are whole: to continue the sweep, type {shlex.join(['biflag', *kept])}"
    return ""


def _fail(message: str, status: int = 2) -> int:
    print(f"biflag: error: {' '.join(message.split())}", file=sys.stderr)  # one line, whatever the message
    return status


if __name__ == "__main__":
    sys.exit(main())
