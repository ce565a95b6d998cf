"""A sweep's plan: the seed list, the ``--set`` overrides, the base config and one run (task) per combination.

Everything is resolved and validated here, before anything is written: an unknown key or algorithm, a bad value or
a bad seed range raises ValueError naming it. Run ids are derived from the combination (``<algorithm>-s<seed>``), so
the same command run again finds the runs it made.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib

from biplab.experiment.config import ExperimentConfig

_SEEDS = re.compile(r"^(\d+)(?:-(\d+))?$")
MAX_RUNS = 100_000
SWEEP_AXES = ("seed", "algorithm")  # what varies between a sweep's runs; everything else is its base config


def parse_seeds(specs: list[str]) -> list[int]:
    """Seeds from ``0-9``, ``3``, ``0-4,10,20-22`` (several arguments allowed), in order, without repeats."""
    seeds: list[int] = []
    for spec in specs:
        for part in spec.split(","):
            m = _SEEDS.match(part.strip())
            if not m:
                raise ValueError(f"--seeds: {part!r} is not a seed or a range A-B of non-negative integers")
            lo = int(m.group(1))
            hi = int(m.group(2)) if m.group(2) is not None else lo
            if hi < lo:
                raise ValueError(f"--seeds: range {part!r} is empty (its end is below its start)")
            if hi - lo >= MAX_RUNS:
                raise ValueError(f"--seeds: range {part!r} has more than {MAX_RUNS} seeds")
            seeds += [s for s in range(lo, hi + 1) if s not in seeds]
    if not seeds:
        raise ValueError("--seeds: no seed given")
    return seeds


def parse_set(items: list[str]) -> dict:
    """``KEY=VALUE`` pairs; a VALUE is read as a TOML value (``0.8``, ``false``, ``[25, 50]``, ``"abs"``), and
    as plain text when it is not one (``reward_form=signed``)."""
    out: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set {item!r}: give KEY=VALUE")
        if key in SWEEP_AXES:
            raise ValueError(f"--set {key}: a sweep's {key}s are given with --{key}s")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out[key] = value
    return out


@dataclasses.dataclass(frozen=True)
class Task:
    """One run of the sweep: its id and its whole resolved config."""

    run_id: str
    config: dict

    @property
    def seed(self) -> int:
        return self.config["seed"]

    @property
    def algorithm(self) -> str:
        return self.config["algorithm"]


@dataclasses.dataclass(frozen=True)
class Plan:
    """Every run of a sweep, and the base config they share (its identity: ``sweep_key``)."""

    tasks: tuple[Task, ...]
    base: dict

    @property
    def sweep_key(self) -> str:
        """The base config as canonical JSON: a database holding another is another sweep's."""
        return json.dumps(self.base, sort_keys=True)


def same_sweep(stored_key: str, key: str) -> bool:
    """Whether a database's ``sweep_key`` names this plan's sweep: the same, or the same once the stored base config
    takes, for each field added since, the value runs recorded before it had (``ExperimentConfig.from_recorded``,
    as ``--resume`` does): a field added with its old behaviour as default does not make a sweep another."""
    if stored_key == key:
        return True
    stored, mine = json.loads(stored_key), json.loads(key)
    if not set(stored) <= set(mine):
        return False
    try:
        upgraded = ExperimentConfig.from_recorded(stored).to_dict()
    except (ValueError, TypeError):
        return False
    return json.dumps({k: upgraded.get(k) for k in mine}, sort_keys=True) == key


def make_plan(seeds: list[int], algorithms: list[str] | None, strides: list[int] | None, config_file: str | None,
              sets: dict, vision: bool | None = None) -> Plan:
    """Resolve and validate every run's config; ValueError names the first problem."""
    data: dict = {}
    if config_file:
        ExperimentConfig.from_toml(config_file)  # the file's own problems first, named as biplab.record names them
        with open(config_file, "rb") as fh:
            data = tomllib.load(fh)
        data.pop("seed", None)  # the seeds are --seeds'
    overrides = dict(sets)
    if strides:
        overrides["strides"] = list(strides)
    if vision is not None:
        overrides["vision"] = vision
    data.update(overrides)
    if algorithms is None:
        algorithms = [data.get("algorithm", ExperimentConfig.algorithm)]
    if len(set(algorithms)) != len(algorithms):
        raise ValueError(f"--algorithms: {algorithms} names an algorithm twice")
    if len(seeds) * len(algorithms) > MAX_RUNS:
        raise ValueError(f"a sweep has at most {MAX_RUNS} runs, this one {len(seeds) * len(algorithms)}")
    tasks = []
    for algorithm in algorithms:
        for seed in seeds:
            try:
                cfg = ExperimentConfig.from_mapping(data, seed=seed, algorithm=algorithm).to_dict()
            except TypeError as exc:  # a value of the wrong kind (a list where a number goes, ...)
                raise ValueError(f"config: {exc}") from None
            tasks.append(Task(f"{algorithm}-s{seed}", cfg))
    base = {k: v for k, v in tasks[0].config.items() if k not in SWEEP_AXES}
    return Plan(tuple(tasks), base)


def toml_text(config: dict) -> str:
    """A config dict as TOML: numbers, booleans, strings and lists of them as JSON spells them (as TOML does), and
    tables (``joint_action_deg``) as inline tables."""
    return "".join(f"{key} = {_toml_value(value)}\n" for key, value in config.items())


def _toml_value(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(value)
