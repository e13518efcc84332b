"""The run-file schema: what specifies a training run, and the tables its files and the index hold.

Below training, the sweep and results, so that each of them (and every notebook)
reads run folders without loading the others. A run folder holds: spec.json (the
`RunSpec`), config.ini (NEAT config used, `load_config`: it also bounds the spec's
population), history.csv (`HISTORY_COLUMNS`, one row per generation), best_genome.json,
genomes/gen_NNNNN.json (the best genome of every `snapshot_every`-th generation and of each
of the last `LAST_BESTS`), metadata.json, and, while it runs, checkpoint.pkl. data/index.csv
has one `run_summary` row (`INDEX_COLUMNS`) per run. What a generation starts from is
`protocol`'s; how a sweep's runs converged, `analysis.convergence`'s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import neat

from biflag.model import sensors
from biflag.model.params import DEFAULT_JITTER, MAX_JITTER, TRAINING_STEPS, Params
from biflag.model.policies import check_mode, load_config
from biflag.model.rewards import reward_arguments, reward_defaults
from biflag.storage import read_csv_columns, read_json

HISTORY_COLUMNS = ["generation", "best", "mean", "std", "species", "best_nodes", "best_connections"]
INDEX_COLUMNS = ["rb", "mode", "seed", "reward", "reward_args", "kT", "generations", "best_fitness", "final_best",
                 "wall_time_s", "biflag"]
#: The index columns of the protocols beyond the paper's, each with its value in a run that does not use it: a
#: folder's index has one only if a run of it uses that protocol, so that every other index stays as it was.
PROTOCOL_COLUMNS = {"realizations": 1, "sense": "", "directions": ""}

#: The generations at a run's end whose best genomes it keeps (genomes/gen_NNNNN.json, shipped in one file by
#: `results`): the candidates of a run's representative, which re-evaluates them (issue 33.2).
LAST_BESTS = 50

#: The version of runs whose metadata names none: they were trained (at least in part) before 0.2.
UNVERSIONED = "0.1.0"

#: Upper bounds of a run's size, beyond which it would hang or overflow rather than finish: refused up front.
MAX_STEPS = 10**7
MAX_POPULATION = 10**5
MAX_GENERATIONS = 10**6
#: Most thermal realizations per generation (docs/thermal-noise.md: 8 already costs 8 times the evaluation).
MAX_REALIZATIONS = 8
#: Light directions per generation of the steering task (docs/steering.md: chosen by measurement), and the most.
DIRECTIONS = 4
MAX_DIRECTIONS = 16
#: The rewards of the steering task, which read the light: a sensed run is scored by one, an unsensed one by none.
LIGHT_REWARDS = ("toward",)

#: Old spellings of RunSpec fields, accepted when reading spec.json files written before the rename.
_OLD_NAMES = {"noise": "jitter"}


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines a training run's result."""

    rb: float
    mode: str
    seed: int
    generations: int = 2000
    population: int = 100
    steps: int = TRAINING_STEPS
    jitter: float = DEFAULT_JITTER  # std of the start-position jitter, units of R_f
    snapshot_every: int = 100
    reward: str = "speed"  # a name in rewards.REWARDS
    reward_args: dict[str, float] = field(default_factory=dict)
    kT: float = 0.0  # thermal energy in units of f_max R_f (Params.kT); 0: the paper's noise-free model
    realizations: int = 1  # K: thermal realizations per generation, shared by the population; fitness their mean
    sense: str | None = None  # a sensor (biflag.model.sensors): the steering task; None: the paper's, no light
    directions: int = DIRECTIONS  # with a sensor: light directions per generation, shared; fitness their mean

    def __post_init__(self) -> None:
        for name in ("seed", "generations", "population", "steps", "snapshot_every", "realizations", "directions"):
            if isinstance(getattr(self, name), bool) or not isinstance(getattr(self, name), int):
                raise ValueError(f"{name} must be an integer, got {getattr(self, name)!r}")
        for name in ("rb", "jitter", "kT"):
            if isinstance(getattr(self, name), bool) or not isinstance(getattr(self, name), (int, float)):
                raise ValueError(f"{name} must be a number, got {getattr(self, name)!r}")
        if not (isinstance(self.mode, str) and isinstance(self.reward, str) and isinstance(self.reward_args, dict)):
            raise ValueError(f"mode and reward must be names and reward_args a mapping, got {self.mode!r}, "
                             f"{self.reward!r}, {self.reward_args!r}")
        check_mode(self.mode)
        if self.sense is not None and not isinstance(self.sense, str):
            raise ValueError(f"sense must be a sensor's name, got {self.sense!r}")
        sensors.check(self.sense, self.mode)  # an unknown sensor, mode S (which cannot turn): one line why
        self._check_task()
        Params(R_b=self.rb, kT=self.kT)  # raises on a bad R_b or kT
        for name in ("generations", "steps", "snapshot_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed}")
        if not min_population(self.mode) <= self.population <= MAX_POPULATION:
            raise ValueError(f"population must be between {min_population(self.mode)} (the NEAT config's species "
                             f"settings) and {MAX_POPULATION}, got {self.population}")
        if not 1 <= self.realizations <= MAX_REALIZATIONS:
            raise ValueError(f"realizations must be between 1 and {MAX_REALIZATIONS}, got {self.realizations}")
        if self.realizations > 1 and not self.kT:
            raise ValueError(f"realizations {self.realizations} needs thermal noise (kT > 0): without it every "
                             "realization is the same")
        if self.steps > MAX_STEPS:
            raise ValueError(f"steps must be at most {MAX_STEPS}, got {self.steps}")
        if self.generations > MAX_GENERATIONS:
            raise ValueError(f"generations must be at most {MAX_GENERATIONS}, got {self.generations}")
        if not 0 <= self.jitter <= MAX_JITTER:  # NaN fails too
            raise ValueError(f"jitter must be between 0 and {MAX_JITTER} R_f (params.MAX_JITTER: a larger one"
                             f" starts some generation with overlapping beads), got {self.jitter}")
        # completed with the reward's defaults, so that a later change of a default cannot pass for this run
        object.__setattr__(self, "reward_args", reward_arguments(self.reward, self.reward_args))

    def _check_task(self) -> None:
        """ValueError unless the reward and the light directions fit the task: a sensed run is scored by a reward
        of the light (LIGHT_REWARDS) over 1..MAX_DIRECTIONS directions, an unsensed one by another reward."""
        if self.sense is None:
            if self.reward in LIGHT_REWARDS:
                raise ValueError(f"reward {self.reward!r} scores swimming toward a light, which only a swimmer with "
                                 "a sensor sees: give one (--sense direction)")
            if self.directions != DIRECTIONS:
                raise ValueError(f"directions {self.directions} are the light directions of a sensed run: give a "
                                 "sensor (--sense)")
        elif self.reward not in LIGHT_REWARDS:
            raise ValueError(f"sensor {self.sense!r} is the steering task's, scored by the reward "
                             f"{' or '.join(LIGHT_REWARDS)} (toward the light), not {self.reward!r}")
        elif not 1 <= self.directions <= MAX_DIRECTIONS:
            raise ValueError(f"directions must be between 1 and {MAX_DIRECTIONS}, got {self.directions}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunSpec:
        """A spec from spec.json (old files: renamed fields accepted, new fields at their defaults)."""
        if not isinstance(data, dict):
            raise ValueError(f"not a run spec: {data!r}")
        data = {_OLD_NAMES.get(k, k): v for k, v in data.items()}
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"not a run spec: unknown fields {sorted(unknown)}")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ValueError(f"not a run spec: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        """The spec as spec.json holds it; an unsensed run's without the steering fields, as it always was."""
        data = asdict(self)
        if self.sense is None:
            del data["sense"], data["directions"]
        return data

    @property
    def name(self) -> str:
        """Folder name: rb{R_b}_{mode}[_{reward}[_{arg}{value}...]][_sense-{sensor}[_D{directions}]]
        [_kT{kT}[_K{realizations}]]_seed{seed}.

        The reward only if it is not the paper's speed (with its parameters that differ
        from their defaults), the sensor only if there is one (its directions if not DIRECTIONS), kT only if it
        is not 0, K only if it is not 1: the paper's runs keep their names.
        """
        defaults = reward_defaults(self.reward)
        reward = "" if self.reward == "speed" else f"_{self.reward}" + "".join(
            f"_{k}{v:g}" for k, v in sorted(self.reward_args.items()) if defaults.get(k) != v)
        sense = "" if self.sense is None else f"_sense-{self.sense}" + (
            f"_D{self.directions}" if self.directions != DIRECTIONS else "")
        thermal = (f"_kT{self.kT:g}" if self.kT else "") + (f"_K{self.realizations}" if self.realizations > 1 else "")
        return f"rb{self.rb:g}_{self.mode}{reward}{sense}{thermal}_seed{self.seed}"

    @property
    def params(self) -> Params:
        return Params(R_b=self.rb, kT=self.kT)

    def config(self) -> neat.Config:
        """The NEAT config the run trains with: its mode's, its population, and num_inputs = 3 + its sensor's."""
        inputs = None if self.sense is None else sensors.inputs(self.sense)
        return load_config(self.mode, self.population, inputs=inputs)


@functools.cache
def min_population(mode: str) -> int:
    """The smallest population the packaged NEAT config's species settings allow: room for ten species.

    neat-python cannot breed a generation whose species outnumber population /
    max(min_species_size, elitism), and the run ends early there (`training.train`). Tried
    (R_b = 5, S, 300 steps): a population of 10 stopped in one of three 600-generation runs,
    20 finished all six 2000-generation runs; the paper's 100 has up to 43 species in the
    shipped runs.
    """
    reproduction = load_config(mode).reproduction_config
    return 10 * max(reproduction.min_species_size, reproduction.elitism)


def read_spec(folder: Path) -> RunSpec:
    """A run's spec.json; ValueError naming the file unless it is a run spec."""
    path = Path(folder) / "spec.json"
    data = read_json(path)
    try:
        return RunSpec.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def read_metadata(folder: Path) -> dict[str, Any]:
    """A run's metadata.json, once it has the shape training writes (ValueError naming the file otherwise): the
    run's spec (its spec.json's), whether it finished, the generations done (all, in a finished run, unless
    `ended_early` says why not), the wall time and the versions; other fields are not read."""
    path = Path(folder) / "metadata.json"
    meta = read_json(path)
    problem = _metadata_problem(meta, read_spec(folder)) if isinstance(meta, dict) else "not a JSON object"
    if problem:
        raise ValueError(f"{path}: not a run's metadata ({problem})")
    return meta


def _metadata_problem(meta: dict[str, Any], spec: RunSpec) -> str | None:
    """What makes meta not the metadata.json training writes for spec's run (None if nothing)."""
    missing = [key for key in ("spec", "finished", "generations_done", "wall_time_s", "versions") if key not in meta]
    if missing:
        return f"no {', '.join(missing)}"
    try:
        if RunSpec.from_dict(meta["spec"]) != spec:
            return "its spec is not the run's spec.json"
    except ValueError as exc:
        return f"spec: {exc}"
    done, finished, wall, versions = (meta[k] for k in ("generations_done", "finished", "wall_time_s", "versions"))
    if type(finished) is not bool or type(done) is not int or not 0 <= done <= spec.generations:
        return f"finished must be true or false and generations_done an integer from 0 to {spec.generations}"
    if type(wall) not in (int, float) or not 0 <= wall < math.inf:
        return f"wall_time_s must be a number of seconds, got {wall!r}"
    if not isinstance(versions, dict) or not all(isinstance(v, str) for v in versions.values()):
        return "versions must map each package to its version"
    if "ended_early" in meta and not (finished and isinstance(meta["ended_early"], str)):
        return "ended_early must say why a finished run stopped"
    if finished and done < spec.generations and "ended_early" not in meta:
        return f"finished after {done} of {spec.generations} generations, and no ended_early says why"
    return None


def is_finished(folder: Path) -> bool:
    """Whether the run's files were written for its last generation (or the one it ended early at); ValueError
    naming metadata.json if it is not a run's metadata (`read_metadata`)."""
    return (Path(folder) / "metadata.json").exists() and read_metadata(folder)["finished"]


def index_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The columns of an index of these `run_summary` rows: INDEX_COLUMNS, then each of PROTOCOL_COLUMNS that
    one of its runs uses."""
    return INDEX_COLUMNS + [c for c, unused in PROTOCOL_COLUMNS.items() if any(row[c] != unused for row in rows)]


def run_summary(folder: Path) -> dict[str, Any]:
    """One row of the index (`INDEX_COLUMNS` and `PROTOCOL_COLUMNS`) from a run folder's files (ValueError naming
    a malformed one)."""
    meta = read_metadata(folder)
    spec = RunSpec.from_dict(meta["spec"])  # spec.json's (`read_metadata`)
    try:
        best = read_csv_columns(folder / "history.csv")["best"]
        return {
            "rb": spec.rb, "mode": spec.mode, "seed": spec.seed, "reward": spec.reward,
            "reward_args": " ".join(f"{k}={v:g}" for k, v in sorted(spec.reward_args.items())), "kT": spec.kT,
            "generations": meta["generations_done"],
            "best_fitness": max(float(x) for x in best), "final_best": float(best[-1]),
            "wall_time_s": meta["wall_time_s"], "biflag": meta["versions"].get("biflag", UNVERSIONED),
            "realizations": spec.realizations, "sense": spec.sense or "",
            "directions": "" if spec.sense is None else spec.directions,
        }
    except (KeyError, IndexError, ValueError) as exc:  # no best column, no row, not a number
        raise ValueError(f"{folder / 'history.csv'}: not a run's history ({exc!r})") from exc
