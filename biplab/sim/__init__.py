"""The biped in dm_control: model, task, ZMP, pattern generator and the paper's walking controllers.

``load(task_name, seed=..., **task_kwargs)`` is the one entry point, like ``dm_control.suite.load``.
"""

from __future__ import annotations

import inspect

import biplab  # noqa: F401  (sets MUJOCO_GL before dm_control is imported)
from biplab.sim import walk_to_object

_DOMAINS = (walk_to_object,)
TASKS = {name: fn for domain in _DOMAINS for name, fn in domain.SUITE.items()}


def load(task_name: str = "walk_to_object", *, seed=None, time_limit=None, environment_kwargs=None,
         **task_kwargs):
    """Return the named task as a ``dm_env.Environment``; all randomness comes from ``seed``."""
    if task_name not in TASKS:
        raise ValueError(f"unknown task {task_name!r}; known tasks: {', '.join(sorted(TASKS))}")
    factory = TASKS[task_name]
    allowed = set(inspect.signature(walk_to_object.WalkToObject.__init__).parameters) - {"self", "random"}
    allowed.add("design")  # the body's open choices (biplab.sim.body.Design), for the body study
    allowed.add("timestep_s")  # the physics step (s), instead of biped.xml's 1 ms
    unknown = sorted(set(task_kwargs) - allowed)
    if unknown:
        raise ValueError(f"unknown option(s) for task {task_name!r}: {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(allowed))}")
    kwargs = {} if time_limit is None else {"time_limit": time_limit}
    return factory(random=seed, environment_kwargs=environment_kwargs, **kwargs, **task_kwargs)


__all__ = ["load", "TASKS"]
