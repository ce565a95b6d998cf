"""The forgetting study's grid as a sweep plan: one run per algorithm, change of the world and seed.

A study is a sweep (``biplab.sweep``) whose runs differ by seed, algorithm and change; everything else is the
study's base config, shared by all its runs: one session of ``strides`` learning strides (no execution phase),
the change at its middle stride (``strides // 2 + 1``), ground-truth navigation (no vision, so nothing is rendered).
The change is part of a run's identity: its run id is ``<algorithm>-<change>-s<seed>``, and the base config
(``Plan.base``, which the sweep's database keeps as ``meta.sweep_config``) leaves it out, so that more seeds,
algorithms or changes extend a study's database and another base config (stride count, share, scale) is refused.
"""

from __future__ import annotations

from biplab.experiment.config import CHANGES, ExperimentConfig
from biplab.rl.config import ALGORITHM_NAMES
from biplab.sweep.plan import MAX_RUNS, Plan, Task

STUDY = "forgetting"
DEFAULT_SEEDS = 10
# One run: 20 learning strides, the change at stride 11. Issue 11's agents walk quasi-static strides of 8-20
# simulated seconds (the old agents': about 1.6 s), measured at about 0.6-0.8 CPU s a learning stride without
# vision: 20 strides are about 14 CPU seconds with the start, and the default study (7 algorithms x 3 changes x 10
# seeds = 210 runs) about 210 x 14 / 1.8 s = 27 minutes of two cores (README, "The study"). Before issue 11 the
# default was 100 strides (0.075 CPU s a stride).
DEFAULT_STRIDES = 20
MIN_STRIDES = 4  # at least two strides before the change
RUN_AXES = ("seed", "algorithm", "change")  # what varies between a study's runs
# The study's exploration schedule: decayed from the first stride (no hold) to 0.9 * 0.99 ** 25 = 0.70, the
# experiment's schedule before its hold. The study asks how learning recovers from a change at the session's middle;
# the experiment's hold (epsilon_hold_share 0.75) would keep that recovery at the first stride's epsilon. ``--set``
# may give others.
STUDY_SCHEDULE = {"epsilon_decay": 0.99, "epsilon_hold_share": 0.0}
# Each algorithm's tuned hyper-parameters: the value ``python -m biplab.study.tune`` chose for it (the same budget
# for every algorithm, three values of one parameter on seeds 9000-9002; README "Baselines"). A study runs every
# algorithm at its own tuned values, unless ``--set`` fixes that key for all of them.
TUNED = {
    "paper_threshold": {"learning_rate": 0.8},
    "paper_decay": {"learning_rate": 0.5},
    "q_learning": {"learning_rate": 0.2},
    "q_decay": {"q_decay_rate": 0.001},
    "dyna_q_plus": {"kappa": 0.001},
    "ruql": {"learning_rate": 0.2},
    "restart_oracle": {"learning_rate": 0.2},
}


def algorithm_names() -> tuple[str, ...]:
    """Every algorithm biplab.rl knows, in its order (the study's default grid)."""
    return tuple(ALGORITHM_NAMES)


def run_id(algorithm: str, change: str, seed: int) -> str:
    """A study run's id: its algorithm, change and seed."""
    return f"{algorithm}-{change}-s{seed}"


def study_plan(seeds: list[int], algorithms: list[str] | None = None, changes: list[str] | None = None,
               strides: int = DEFAULT_STRIDES, sets: dict | None = None) -> Plan:
    """Every run of the study resolved and validated (ValueError names the first problem), seeds outermost so that
    an interrupted study has every cell's first seeds."""
    algorithms = list(algorithms or algorithm_names())
    changes = list(changes or CHANGES)
    for name, values, known in (("--algorithms", algorithms, ALGORITHM_NAMES), ("--changes", changes, CHANGES)):
        unknown = [v for v in values if v not in known]
        if unknown:
            raise ValueError(f"{name}: unknown {', '.join(unknown)}; known: {', '.join(known)}")
        if len(set(values)) != len(values):
            raise ValueError(f"{name}: {values} names one twice")
    if strides < MIN_STRIDES:
        raise ValueError(f"--strides: at least {MIN_STRIDES} (two strides before the change), got {strides}")
    if len(seeds) * len(algorithms) * len(changes) > MAX_RUNS:
        raise ValueError(f"a study has at most {MAX_RUNS} runs")
    sets = dict(sets or {})
    fixed = [k for k in sets if k in RUN_AXES]
    if fixed:
        raise ValueError(f"--set {fixed[0]}: a study's {fixed[0]}s are given with --{fixed[0]}s")
    data = dict(dict(strides=[strides], execute=False, vision=False, change_stride=0, **STUDY_SCHEDULE), **sets)
    tasks = []
    for seed in seeds:
        for change in changes:
            for algorithm in algorithms:
                tuned = {k: v for k, v in TUNED.get(algorithm, {}).items() if k not in sets}
                try:
                    cfg = ExperimentConfig.from_mapping(dict(data, **tuned), seed=seed, algorithm=algorithm,
                                                        change=change)
                except TypeError as exc:  # a value of the wrong kind
                    raise ValueError(f"config: {exc}") from None
                tasks.append(Task(run_id(algorithm, change, seed), cfg.to_dict()))
    per_algorithm = {k for values in TUNED.values() for k in values if k not in sets}  # they follow the algorithm
    base = {k: v for k, v in tasks[0].config.items() if k not in RUN_AXES and k not in per_algorithm}
    tuned = {a: {k: v for k, v in TUNED.get(a, {}).items() if k not in sets} for a in ALGORITHM_NAMES}
    return Plan(tuple(tasks), dict(base, study=STUDY, tuned=tuned))
