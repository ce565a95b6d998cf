"""Does what the agents do decide how the robot walks? One session per policy on the same seed, side by side.

``python -m biplab.experiment.ablation [--strides N] [--seed S] [--json] [--config FILE.toml]`` walks N strides
with each policy moving the swing leg's hip, knee and ankle pitch and prints one object keyed by policy:

- ``pattern``: no agents; the pattern generator's reference, touch-down on its schedule;
- ``random``: a uniformly drawn action every iteration (touch-down waits for them, up to the stuck rule);
- ``learnt``: the experiment itself, N learning strides and then N execution strides; the execution is reported;
- ``oracle``: every iteration, the action that lands the joint nearest its goal.

``--algorithm NAME`` runs the learnt policy with another algorithm (e.g. q_learning beside the default paper_decay).
Each entry has ``falls_per_stride``, ``zmp_inside_ratio`` (mean over strides of the share of ticks whose
cart-table ZMP lies in the support polygon), ``stride_sim_s`` (mean simulated seconds per stride, falls' resets
included) and ``iterations_median`` (per joint; null for ``pattern``, which has no episodes). Every session uses the
config (default: the experiment's defaults) with ground-truth goals instead of vision (the policies, not vision,
are compared). ``--table SEED=FILE.json ...`` prints several seeds' ``--json`` outputs as one Markdown table with
the issue's checks counted over the seeds.
"""

from __future__ import annotations

import sys

import numpy as np

from biplab import cli
from biplab.experiment import loop, policies
from biplab.experiment.config import ExperimentConfig
from biplab.record import MemorySink, RunInfo
from biplab.sim import body

POLICIES = {"pattern": "pattern", "random": "random", "learnt": "agent", "oracle": "oracle"}


def measure(config: ExperimentConfig, policy: str) -> dict:
    """Walk one session of ``config`` (its first stride count) with ``policy``; return the measures of its last
    phase (the learnt policy: execution; a baseline: its one phase of as many strides)."""
    sink = MemorySink()
    sink.wants_checkpoints = False  # nothing here resumes
    run_id = f"ablation-{policy}"
    sink.start_run(RunInfo(run_id, config.seed, config.algorithm, config.to_dict()))
    seq = np.random.SeedSequence(config.seed).spawn(len(config.strides))[0]
    session = loop.Session(config, 0, seq, run_id, sink)
    policies.use(session, policy, config.seed)
    phase = "execute" if policy == "agent" else "learn"
    todo = session.strides_left() if policy == "agent" else [("learn", k) for k in range(1, session.n_strides + 1)]
    falls, zmp, sim = [], [], []
    for ph, stride in todo:
        gait = session.run_stride(ph, stride)
        if ph == phase:
            falls.append(bool(gait["fell"]))
            zmp.append(gait["zmp_inside_ratio"])
            sim.append(session.last_stride_sim_s)
    out = dict(falls_per_stride=float(np.mean(falls)), zmp_inside_ratio=float(np.mean(zmp)),
               stride_sim_s=float(np.mean(sim)), iterations_median=None)
    if policy != "pattern":
        ep = sink.frame("episodes")
        ep = ep[ep.phase == phase]
        out["iterations_median"] = {j: float(np.median(ep[ep.joint == j].iterations)) for j in body.RL_JOINTS}
    return out


def ablation(base: ExperimentConfig) -> dict:
    """The measures of every policy of ``POLICIES`` on ``base``'s seed and first stride count."""
    return {name: measure(base, policy) for name, policy in POLICIES.items()}


def verdicts(result: dict) -> dict:
    """The issue's checks on one seed's result: random clearly worse than learnt, learnt near the oracle's
    iterations, learnt's ZMP near the pattern's, no falls for learnt and oracle."""
    p, r, l, o = (result[k] for k in ("pattern", "random", "learnt", "oracle"))
    return {
        "random_worse": r["stride_sim_s"] >= 1.3 * l["stride_sim_s"]
        or r["zmp_inside_ratio"] <= l["zmp_inside_ratio"] - 0.1,
        "learnt_iterations_le_1.25x_oracle": all(l["iterations_median"][j] <= 1.25 * o["iterations_median"][j]
                                                 for j in body.RL_JOINTS),
        "learnt_zmp_ge_0.9x_pattern": l["zmp_inside_ratio"] >= 0.9 * p["zmp_inside_ratio"],
        "no_falls_learnt_oracle": l["falls_per_stride"] == 0 and o["falls_per_stride"] == 0,
    }


def table(results: dict) -> str:
    """A Markdown table of several seeds' results (seed -> result) with the checks per seed."""
    lines = ["| seed | policy | falls/stride | ZMP inside | stride sim s | iterations hip/knee/ankle |",
             "|---:|---|---:|---:|---:|---|"]
    for seed, result in sorted(results.items()):
        for name, row in result.items():
            it = row["iterations_median"]
            its = "-" if it is None else "/".join(f"{it[j]:g}" for j in body.RL_JOINTS)
            lines.append(f"| {seed} | {name} | {row['falls_per_stride']:.2f} | {row['zmp_inside_ratio']:.3f} | "
                         f"{row['stride_sim_s']:.2f} | {its} |")
    lines += ["", "| check | seeds passing |", "|---|---:|"]
    checks = {seed: verdicts(r) for seed, r in results.items()}
    for name in next(iter(checks.values())):
        lines.append(f"| {name} | {sum(c[name] for c in checks.values())} of {len(checks)} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Command-line entry point."""
    parser = cli.ArgumentParser(prog="python -m biplab.experiment.ablation", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", help="TOML file of ExperimentConfig fields")
    parser.add_argument("--algorithm", help="the learnt policy's algorithm (default: the config's)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--table", nargs="+", metavar="SEED=FILE.json",
                        help="print a Markdown table of earlier --json outputs (no sessions are run)")
    args = parser.parse_args(argv)
    if args.table:
        import json

        try:
            results = {int(a.split("=", 1)[0]): json.loads(open(a.split("=", 1)[1]).read()) for a in args.table}
        except (OSError, ValueError, IndexError) as exc:
            parser.error(f"--table wants SEED=FILE.json of --json outputs: {exc}")
        print(table(results))
        return 0
    try:
        over = dict(strides=(args.strides,), seed=args.seed, vision=False, algorithm=args.algorithm)
        base = (ExperimentConfig.from_toml(args.config, **over) if args.config else
                ExperimentConfig.from_mapping({}, **over))
    except ValueError as exc:
        parser.error(str(exc))
    result = ablation(base)
    if args.json:
        import json

        print(json.dumps(result))
    else:
        for name, row in result.items():
            print(name, row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
