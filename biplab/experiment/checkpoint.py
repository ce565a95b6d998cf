"""A session's state as bytes and back: what ``python -m biplab.record --resume`` continues from.

Everything that decides what happens next is saved: the walker, the six agents (Q and lookup tables, their random
generators), the vision goal's memory, the target watcher, the session's counters, the task's random state and the
whole MuJoCo ``mjData`` (warm starts and sensor values included), so the continuation is bit-identical to a run that
never stopped. The environment, its physics and the sink are not saved: they are referred to by name and the
session being restored supplies its own (built from the same config, index and seed).
"""

from __future__ import annotations

import io
import pickle

import mujoco

# The session attributes a checkpoint holds.
SESSION_STATE = ("walker", "agents", "goal_fn", "watcher", "step", "falls", "done", "iterations", "wall",
                 "_carried", "_prev_vel", "_frames_seen")


def save(session) -> bytes:
    """The session's state after its last stride (a pickle; the sink stores it compressed)."""
    env = session.env
    buf = io.BytesIO()
    pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
    shared = {id(env): "env", id(session.physics): "physics", id(session.sink): "sink"}
    pickler.persistent_id = lambda obj: shared.get(id(obj))
    pickler.dump(dict({k: getattr(session, k) for k in SESSION_STATE}, mjdata=session.physics.data.ptr,
                      env_counters=(env._step_count, env._reset_next_step), task_random=env.task.random.get_state()))
    return buf.getvalue()


def restore(session, state: bytes) -> None:
    """Put ``save`` bytes back into a freshly built session; ValueError when they cannot be read."""
    env = session.env
    shared = {"env": env, "physics": session.physics, "sink": session.sink}
    try:
        unpickler = pickle.Unpickler(io.BytesIO(state))
        unpickler.persistent_load = shared.__getitem__
        saved = unpickler.load()
    except Exception as exc:  # a checkpoint of another biplab version, or damaged bytes
        raise ValueError(f"the checkpoint of session {session.n_strides} cannot be read by this biplab "
                         f"({type(exc).__name__}: {exc})") from exc
    for key in SESSION_STATE:
        setattr(session, key, saved[key])
    mujoco.mj_copyData(session.physics.data.ptr, session.physics.model.ptr, saved["mjdata"])
    env._step_count, env._reset_next_step = saved["env_counters"]
    env.task.random.set_state(saved["task_random"])
