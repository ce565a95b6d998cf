"""The hierarchical joint order (hip, then knee, then ankle by default) and the (leg, joint) schedule of a stride."""

from __future__ import annotations

from typing import Iterable

LEGS = ("left", "right")
JOINTS = ("hip", "knee", "ankle")
DEFAULT_JOINT_ORDER = ("hip", "knee", "ankle")
# The paper gives the start pose of the right leg first; the loop may pass another leg order.
DEFAULT_LEG_ORDER = ("right", "left")


def _validated(kind: str, order: Iterable[str], known: tuple[str, ...]) -> tuple[str, ...]:
    result = tuple(order)
    for name in result:
        if name not in known:
            raise ValueError(f"unknown {kind} {name!r} in {kind}_order; known: {', '.join(known)}")
    seen: set[str] = set()
    for name in result:
        if name in seen:
            raise ValueError(f"{kind} {name!r} repeated in {kind}_order {result!r}")
        seen.add(name)
    if not result:
        raise ValueError(f"{kind}_order must name at least one {kind}")
    return result


def validate_joint_order(joint_order: Iterable[str]) -> tuple[str, ...]:
    """The order as a tuple; an unknown or repeated joint raises ValueError naming it."""
    return _validated("joint", joint_order, JOINTS)


def validate_leg_order(leg_order: Iterable[str]) -> tuple[str, ...]:
    """The leg order as a tuple; an unknown or repeated leg raises ValueError naming it."""
    return _validated("leg", leg_order, LEGS)


def stride_schedule(
    joint_order: Iterable[str] = DEFAULT_JOINT_ORDER, leg_order: Iterable[str] = DEFAULT_LEG_ORDER
) -> tuple[tuple[str, str], ...]:
    """(leg, joint) pairs of one stride: each leg in turn, its joints in the hierarchical order (validated first)."""
    joints = validate_joint_order(joint_order)
    legs = validate_leg_order(leg_order)
    return tuple((leg, joint) for leg in legs for joint in joints)


def agent_key(leg: str, joint: str) -> str:
    """Name of the agent of one joint, e.g. 'right_hip' (validated)."""
    validate_leg_order([leg])
    validate_joint_order([joint])
    return f"{leg}_{joint}"
