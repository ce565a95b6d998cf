"""A session's state as data and back: what ``python -m biplab.record --resume`` continues from.

A checkpoint holds data only: an ``.npz`` archive (read with ``allow_pickle=False``) of numeric arrays and one
UTF-8 JSON document. Nothing read back is unpickled, evaluated or imported:

- ``mjstate``: the MuJoCo state, ``mujoco.mj_getState(..., mjSTATE_INTEGRATION)`` (positions, velocities, actuator
  and warm-start state, controls, mocap poses of the arena objects, user data such as the target's index, time);
  restoring sets it with ``mj_setState`` and recomputes the derived quantities with ``mj_forward``.
- ``state_json``: the session's state (``SESSION_STATE``) as a tree of numbers, strings, lists and tagged nodes:
  ``{"array": k}`` for the archive's array ``a<k>``, a numpy scalar, a generator's ``bit_generator.state`` (a
  JSON-able dict), an object's ``state_dict()`` (the agents': Q and lookup tables, counters and generator, see
  ``rl.JointAgent.state_dict``; the task's: its random state and the approach's counters) and the fields of the
  walker's and the vision goal's objects.

What a checkpoint can change is data, never behaviour: an object's fields are written into the object of the same
class that the freshly built session already has at that place (built from the same config, index and seed); a
new object is made only of a dataclass defined in ``biplab`` (a plain record: a step plan, a detection), without
running its ``__init__``; functions, methods, the environment, the physics and the sink are never stored and stay
the fresh session's. Anything else in a checkpoint (an unknown tag, a class outside ``biplab`` or one that is not
a dataclass where the session has none, a shape that does not fit) raises ValueError with one line.

The environment's own counters need no saving: the session's environment has no time limit (``sim.load``'s
default), so its step count decides nothing, and the session resets it after every fall, so the restored,
freshly reset environment steps exactly as the interrupted one would have.
"""

from __future__ import annotations

import collections
import dataclasses
import io
import json
import sys
import types
import zipfile

import mujoco
import numpy as np

FORMAT = 1
# The session attributes a checkpoint holds.
SESSION_STATE = ("walker", "agents", "goal_fn", "task", "step", "falls", "done", "iterations", "wall",
                 "_carried", "_prev_vel", "_frames_seen")
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
MAX_BYTES = 1 << 30  # a checkpoint's archive may unpack to at most this much
_SCALAR_KINDS = "biuf"  # numpy scalars and arrays a checkpoint may hold: bool, integer, float
_MISSING = object()
# The only bit generators a checkpoint may name (numpy's own).
_BIT_GENERATORS = {name: getattr(np.random, name) for name in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")}


def save(session) -> bytes:
    """The session's state after its last stride as ``.npz`` bytes (the sink stores them compressed)."""
    physics = session.physics
    encoder = _Encoder(keep={id(session.env), id(physics), id(session.sink)})
    tree = {k: encoder.encode(getattr(session, k)) for k in SESSION_STATE}  # the task: its state_dict()
    size = mujoco.mj_stateSize(physics.model.ptr, STATE_SPEC)
    mjstate = np.empty(size)
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, mjstate, STATE_SPEC)
    doc = {"format": FORMAT, "session": tree}
    text = json.dumps(doc, separators=(",", ":")).encode()
    buf = io.BytesIO()
    np.savez(buf, mjstate=mjstate, state_json=np.frombuffer(text, dtype=np.uint8),
             **{f"a{k}": a for k, a in enumerate(encoder.arrays)})
    return buf.getvalue()


def read(state: bytes) -> tuple[dict, np.ndarray, dict[str, np.ndarray]]:
    """Parse ``save`` bytes into (JSON document, MuJoCo state, arrays) and check every node of the tree;
    ValueError naming what is wrong when they are not a checkpoint of this biplab."""
    try:
        with zipfile.ZipFile(io.BytesIO(state)) as archive:
            if sum(i.file_size for i in archive.infolist()) > MAX_BYTES:
                raise ValueError(f"it unpacks to more than {MAX_BYTES} bytes")
        with np.load(io.BytesIO(state), allow_pickle=False) as npz:
            files = {name: npz[name] for name in npz.files}
        doc = json.loads(files.pop("state_json").tobytes().decode())
        mjstate = files.pop("mjstate")
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError(f"format {doc.get('format') if isinstance(doc, dict) else None!r}, expected {FORMAT}")
        for name, a in files.items():
            if a.dtype.kind not in _SCALAR_KINDS:
                raise ValueError(f"array {name} has dtype {a.dtype}")
        missing = [k for k in SESSION_STATE if k not in doc.get("session", {})]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
        dry = _Decoder(files, dry=True)  # every tag, class and array is checked
        for key in SESSION_STATE:
            dry.decode(doc["session"][key], _MISSING)
    except ValueError:
        raise
    except Exception as exc:  # not a zip, no such member, bad JSON, an object array, ...
        raise ValueError(f"{type(exc).__name__}: {exc}") from None
    return doc, mjstate, files


def check(state: bytes, n_strides: int) -> None:
    """Raise ValueError (one line) unless ``state`` reads as a checkpoint (before a resume starts anything).

    A checkpoint names classes of loaded modules only: import the session's (``biplab.experiment.loop``) first.
    """
    try:
        read(state)
    except ValueError as exc:
        raise ValueError(f"the checkpoint of session {n_strides} is not a biplab checkpoint ({exc})") from None


def restore(session, state: bytes) -> None:
    """Put ``save`` bytes back into a freshly built session; ValueError when they do not fit it."""
    try:
        doc, mjstate, arrays = read(state)
        physics = session.physics
        size = mujoco.mj_stateSize(physics.model.ptr, STATE_SPEC)
        if mjstate.shape != (size,) or mjstate.dtype != np.float64:
            raise ValueError(f"MuJoCo state of shape {mjstate.shape}, this model has {size} values")
        decoder = _Decoder(arrays)
        values = {k: decoder.decode(doc["session"][k], getattr(session, k)) for k in SESSION_STATE}
    except Exception as exc:  # ValueError from the checks, or a tree the session's objects refuse
        reason = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
        raise ValueError(f"the checkpoint of session {session.n_strides} does not fit this biplab ({reason})") \
            from None
    for key, value in values.items():
        setattr(session, key, value)
    mujoco.mj_setState(physics.model.ptr, physics.data.ptr, mjstate, STATE_SPEC)
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)


class _Encoder:
    """Turns a session's state into a JSON tree; arrays go to ``arrays``. Shared objects are stored once and
    referred to (``{"ref": n}``), so that, for example, the walker's plan and its controllers' stay one object."""

    def __init__(self, keep: set[int]) -> None:
        self.keep, self.arrays, self.memo = keep, [], {}
        self.alive = []  # every memoised object stays alive while encoding, so that no id is reused

    def encode(self, obj):
        if isinstance(obj, np.generic):  # before float: numpy's float64 is a float
            return {"scalar": obj.dtype.str, "value": self.encode(obj.item())}
        if obj is None or isinstance(obj, (bool, int, str)):
            return obj
        if isinstance(obj, float):
            return {"float": repr(obj)}  # exact, and NaN and infinities too
        if id(obj) in self.keep or isinstance(obj, (types.FunctionType, types.MethodType, types.BuiltinFunctionType,
                                                    types.ModuleType, type)):
            return {"keep": type(obj).__name__}
        if id(obj) in self.memo:
            return {"ref": self.memo[id(obj)]}
        self.memo[id(obj)] = len(self.memo)
        self.alive.append(obj)
        return dict(self._node(obj), id=self.memo[id(obj)])

    def _node(self, obj) -> dict:
        if isinstance(obj, np.ndarray):
            if obj.dtype.kind not in _SCALAR_KINDS:
                raise TypeError(f"a checkpoint holds numeric arrays only, not dtype {obj.dtype}")
            self.arrays.append(obj)
            return {"array": len(self.arrays) - 1}
        if isinstance(obj, np.random.Generator):
            return {"generator": self.encode(obj.bit_generator.state)}
        if isinstance(obj, collections.deque):
            return {"deque": [self.encode(v) for v in obj], "maxlen": obj.maxlen}
        if isinstance(obj, (list, tuple)):
            return {type(obj).__name__: [self.encode(v) for v in obj]}
        if isinstance(obj, dict):
            return {"dict": [[self.encode(k), self.encode(v)] for k, v in obj.items()]}
        cls = type(obj)
        if not cls.__module__.startswith("biplab."):
            raise TypeError(f"a checkpoint cannot hold a {cls.__module__}.{cls.__qualname__}")
        if callable(getattr(obj, "state_dict", None)) and callable(getattr(obj, "load_state_dict", None)):
            return {"class": _name(cls), "state_dict": self.encode(obj.state_dict())}
        fields = vars(obj)
        skip = getattr(obj, "CHECKPOINT_SKIP", ())
        return {"class": _name(cls), "fields": {k: {"keep": "skipped"} if k in skip else self.encode(v)
                                                for k, v in fields.items()}}


class _Decoder:
    """Turns a JSON tree back into values, writing into the fresh session's objects where they exist."""

    def __init__(self, arrays: dict[str, np.ndarray], dry: bool = False) -> None:
        self.arrays, self.memo, self.dry = arrays, {}, dry  # dry: check the tree without a session

    def decode(self, node, fresh):
        if node is None or isinstance(node, (bool, int, str)):
            return node
        if not isinstance(node, dict):
            raise ValueError(f"unexpected {type(node).__name__} node")
        if "ref" in node:
            if node["ref"] not in self.memo:
                raise ValueError(f"a reference to object {node['ref']!r} before it")
            return self.memo[node["ref"]]
        if "keep" in node:
            if fresh is _MISSING and not self.dry:
                raise ValueError(f"nothing in the session to keep for a {node['keep']}")
            return None if fresh is _MISSING else fresh
        if "float" in node:
            return float(node["float"])
        if "scalar" in node:
            dtype = np.dtype(node["scalar"])
            if dtype.kind not in _SCALAR_KINDS:
                raise ValueError(f"scalar of dtype {dtype}")
            return dtype.type(self.decode(node["value"], _MISSING))
        value = self._node(node, fresh)
        self.memo[node.get("id")] = value
        return value

    def _node(self, node: dict, fresh):
        if "array" in node:
            return self.arrays[f"a{int(node['array'])}"].copy()
        if "generator" in node:
            state = self.decode(node["generator"], _MISSING)
            if not (isinstance(state, dict) and state.get("bit_generator") in _BIT_GENERATORS):
                raise ValueError("a generator of an unknown bit generator")
            rng = fresh if isinstance(fresh, np.random.Generator) \
                and type(fresh.bit_generator).__name__ == state["bit_generator"] \
                else np.random.Generator(_BIT_GENERATORS[state["bit_generator"]]())
            rng.bit_generator.state = state
            return rng
        if "deque" in node:
            return collections.deque(self._items(node["deque"], fresh), maxlen=node["maxlen"])
        for kind in ("list", "tuple"):
            if kind in node:
                return (list if kind == "list" else tuple)(self._items(node[kind], fresh))
        if "dict" in node:
            out = {}
            for key, value in node["dict"]:
                k = self.decode(key, _MISSING)
                out[k] = self.decode(value, fresh.get(k, _MISSING) if isinstance(fresh, dict) else _MISSING)
            return out
        if "class" in node:
            return self._object(node, fresh)
        raise ValueError(f"unknown node {sorted(node)}")

    def _items(self, nodes: list, fresh) -> list:
        same = isinstance(fresh, (list, tuple, collections.deque)) and len(fresh) == len(nodes)
        return [self.decode(v, fresh[i] if same else _MISSING) for i, v in enumerate(nodes)]

    def _object(self, node: dict, fresh):
        cls = _class(node["class"])
        in_place = fresh is not _MISSING and type(fresh) is cls and not dataclasses.is_dataclass(cls)
        if "state_dict" in node:
            if not in_place and not (self.dry and fresh is _MISSING):
                raise ValueError(f"a {node['class']} where the session has a {type(fresh).__name__}")
            state = self.decode(node["state_dict"], _MISSING)
            if in_place:
                fresh.load_state_dict(state)
            return fresh
        if not in_place and not dataclasses.is_dataclass(cls) and not (self.dry and fresh is _MISSING):
            raise ValueError(f"a {node['class']} where the session has "
                             f"{'nothing' if fresh is _MISSING else 'a ' + type(fresh).__name__}")
        if not in_place and (cls.__new__ is not object.__new__ or hasattr(cls, "__slots__")):
            raise ValueError(f"{node['class']} is not a plain record")
        obj = fresh if in_place else object.__new__(cls)
        self.memo[node.get("id")] = obj  # the object's fields may refer back to it
        old = vars(fresh) if fresh is not _MISSING and type(fresh) is cls else {}
        fields = {k: self.decode(v, old.get(k, _MISSING)) for k, v in node["fields"].items()}
        vars(obj).clear()
        vars(obj).update(fields)
        return obj


def _name(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _class(name: str):
    """The class ``module:qualname`` of an already imported biplab module (nothing is imported here)."""
    module, _, qualname = str(name).partition(":")
    if not module.startswith("biplab.") or module not in sys.modules:
        raise ValueError(f"class {name!r} is not one of biplab's loaded modules")
    obj = sys.modules[module]
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
    if not isinstance(obj, type) or obj.__module__ != module:
        raise ValueError(f"{name!r} is not a class of {module}")
    return obj
