"""CPU seconds per simulated second of the experiment loop: ``python tests/tick_cost.py [STRIDES] [--no-vision]``.

Runs one session (seed 5, learning then execution, no recording) and prints its CPU time, simulated time and their
ratio. The machine is shared: compare two checkouts by running each one's copy alternately, twice each
(``PYTHONPATH=OTHER_CHECKOUT python OTHER_CHECKOUT/tests/tick_cost.py``), and read the ratios side by side.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("strides", type=int, nargs="?", default=2)
    parser.add_argument("--no-vision", action="store_true")
    args = parser.parse_args()
    import numpy as np

    import biplab
    from biplab.experiment import loop
    from biplab.experiment.config import ExperimentConfig
    from biplab.record import MemorySink, RunInfo

    config = ExperimentConfig(strides=(args.strides,), vision=not args.no_vision, seed=5, execute=True)
    sink = MemorySink()
    sink.wants_checkpoints = False
    sink.start_run(RunInfo("tick-cost", config.seed, config.algorithm, config.to_dict()))
    session = loop.Session(config, 0, np.random.SeedSequence(config.seed).spawn(1)[0], "tick-cost", sink)
    cpu, sim = time.process_time(), 0.0
    for phase, stride in session.strides_left():
        session.run_stride(phase, stride)
        sim += session.last_stride_sim_s
    cpu = time.process_time() - cpu
    print(f"{os.path.dirname(biplab.__file__)}: cpu {cpu:.2f} s, sim {sim:.2f} s, cpu/sim {cpu / sim:.4f}")


if __name__ == "__main__":
    main()
