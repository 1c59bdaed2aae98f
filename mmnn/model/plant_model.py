r"""The true arm: the nominal Pinocchio model with what really differs.

Builds the plant's model from the nominal one — the model the controllers'
knowledge is cut from stays untouched:

- :func:`with_link_changes`: per-link factors on mass and rotational
  inertia and an offset of the centre of mass (model error);
- :func:`with_payload`: a rigid load on a frame (an unknown payload);
- :func:`with_passive_joint`: a passive revolute joint inserted in the
  macro (a flexible macro), with :func:`passive_joint_stiffness` setting its
  stiffness from a requested first-mode frequency.

Inertia changes are checked for physical validity (positive mass, a
symmetric positive-definite rotational inertia that satisfies the triangle
inequality).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFound, InvalidParameter, JointNotFound

#: Joint models a passive joint can copy (revolute about a fixed axis).
_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def check_inertia(inertia: pin.Inertia, what: str) -> None:
    """Require a physically valid rigid-body inertia.

    Raises:
        InvalidParameter: mass not finite and > 0, or a rotational inertia
            that is not symmetric positive definite or violates the triangle
            inequality (each principal moment <= the sum of the other two).
    """
    mass = float(inertia.mass)
    if not (np.isfinite(mass) and mass > 0.0):
        raise InvalidParameter(f"{what} mass", mass, "must be finite and > 0")
    rotational = np.asarray(inertia.inertia)
    if not np.all(np.isfinite(rotational)) or not np.allclose(
        rotational,
        rotational.T,
        rtol=0.0,
        atol=1e-12 * max(np.abs(rotational).max(), 1),
    ):
        raise InvalidParameter(f"{what} inertia", rotational.tolist(), "not symmetric")
    moments = np.linalg.eigvalsh(rotational)
    scale = max(moments.max(), 1e-300)
    if moments.min() < -1e-12 * scale:
        raise InvalidParameter(
            f"{what} inertia", moments.tolist(), "not positive semi-definite"
        )
    total = moments.sum()
    if np.any(moments > total - moments + 1e-9 * scale):
        raise InvalidParameter(
            f"{what} inertia",
            moments.tolist(),
            "principal moments violate the triangle inequality",
        )


def _link_joint(model: pin.Model, link: str) -> int:
    """The joint carrying a link (BODY frame) of the model."""
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    if link not in bodies:
        raise FrameNotFound(link, bodies, "the model's links")
    return model.frames[model.getFrameId(link, pin.FrameType.BODY)].parentJoint


def with_link_changes(
    model: pin.Model,
    mass_factor: Mapping[str, float] | None = None,
    inertia_factor: Mapping[str, float] | None = None,
    com_offset: Mapping[str, Sequence[float]] | None = None,
) -> pin.Model:
    """A copy of ``model`` whose links have other inertias.

    Each change applies to the inertia carried by the named link's joint
    (the link and whatever is fixed to it): mass times its factor, the
    rotational inertia about the centre of mass times its factor, the
    centre of mass moved by the offset (in the link's joint frame [m]).

    Raises:
        FrameNotFound: an unknown link.
        InvalidParameter: a factor <= 0, or an invalid resulting inertia.
    """
    out = pin.Model(model)
    mass_factor, inertia_factor = dict(mass_factor or {}), dict(inertia_factor or {})
    com_offset = dict(com_offset or {})
    for link in set(mass_factor) | set(inertia_factor) | set(com_offset):
        jid = _link_joint(out, link)
        old = out.inertias[jid]
        fm = float(mass_factor.get(link, 1.0))
        fi = float(inertia_factor.get(link, 1.0))
        for name, factor in (("mass_factor", fm), ("inertia_factor", fi)):
            if not (np.isfinite(factor) and factor > 0.0):
                raise InvalidParameter(f"{name} of {link}", factor, "must be > 0")
        offset = np.asarray(com_offset.get(link, (0.0, 0.0, 0.0)), dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise InvalidParameter(
                f"com_offset of {link}", offset.tolist(), "needs 3 numbers [m]"
            )
        new = pin.Inertia(old.mass * fm, old.lever + offset, old.inertia * fi)
        check_inertia(new, f"link {link}")
        out.inertias[jid] = new
    return out


def with_payload(
    model: pin.Model,
    frame: str,
    mass: float,
    com: Sequence[float] = (0.0, 0.0, 0.0),
    inertia: Sequence[float] = (0.0, 0.0, 0.0),
) -> pin.Model:
    """A copy of ``model`` carrying a rigid load on ``frame``.

    Args:
        model: the arm.
        frame: the frame the load is fixed to (the end-effector).
        mass: [kg], > 0.
        com: its centre of mass in the frame [m].
        inertia: principal moments about the centre of mass, in the frame's
            axes [kg m^2], >= 0 (zeros: a point mass).

    Raises:
        FrameNotFound: no such frame.
        InvalidParameter: a mass <= 0 or an invalid inertia.
    """
    names = [f.name for f in model.frames]
    if frame not in names:
        raise FrameNotFound(frame, names, "the model")
    moments = np.asarray(inertia, dtype=float)
    if (
        moments.shape != (3,)
        or np.any(moments < 0.0)
        or not np.all(np.isfinite(moments))
    ):
        raise InvalidParameter("payload inertia", list(inertia), "needs 3 moments >= 0")
    body = pin.Inertia(float(mass), np.asarray(com, dtype=float), np.diag(moments))
    if not (np.isfinite(mass) and mass > 0.0):
        raise InvalidParameter("payload mass", mass, "must be finite and > 0")
    if np.any(moments > 0.0):
        check_inertia(body, "payload")
    out = pin.Model(model)
    parent = out.frames[out.getFrameId(frame)]
    out.appendBodyToJoint(parent.parentJoint, body, parent.placement)
    return out


def _child_joints(model: pin.Model, jid: int) -> list[int]:
    return [j for j in range(1, model.njoints) if model.parents[j] == jid]


def _rod_part(inertia: pin.Inertia, start: float, stop: float, tip: np.ndarray):
    """The part [start, stop] (fractions) of a uniform rod from 0 to ``tip``."""
    length = stop - start
    mass = inertia.mass * length
    center = 0.5 * (start + stop) * tip
    return pin.Inertia(mass, center, inertia.inertia * length**3)


def with_passive_joint(
    model: pin.Model,
    after: str,
    position: float,
    name: str,
    armature: float = 0.0,
) -> pin.Model:
    """A copy of ``model`` with a passive revolute joint inserted after ``after``.

    The new joint turns about the same axis as ``after`` and sits at
    ``position`` (a fraction) of the way from ``after``'s origin to its child
    joint. Everything beyond it — the child joints and frames, and the part
    of ``after``'s link past the split — is carried by the new joint:

    - ``position > 0``: the link is split as a uniform rod along the segment
      (it must be one: its centre of mass at the segment's middle); each
      part keeps its share of mass, its rotational inertia scaled by the
      cube of its length fraction, so the link's inertia about its joint is
      unchanged;
    - ``position = 0``: the whole link moves beyond the new joint (series
      elasticity), and ``after`` keeps only the motor-side ``armature``
      [kg m^2], which must then be > 0.

    Raises:
        JointNotFound: ``after`` is not a joint.
        InvalidParameter: ``after`` is not a revolute joint about a
            coordinate axis with exactly one child joint, a position outside
            [0, 1), a link that is not a rod, or a zero armature at
            position 0.
    """
    names = list(model.names)
    if after not in names[1:]:
        raise JointNotFound(after, names[1:], "the model")
    split_id = model.getJointId(after)
    kind = model.joints[split_id].shortname()
    if kind not in _AXES:
        raise InvalidParameter(
            f"flexible joint {after}", kind, "must be revolute about x, y or z"
        )
    children = _child_joints(model, split_id)
    if len(children) != 1:
        raise InvalidParameter(
            f"flexible joint {after}", len(children), "needs exactly one child joint"
        )
    if not 0.0 <= position < 1.0:
        raise InvalidParameter("flexible position", position, "must be in [0, 1)")
    tip = np.asarray(model.jointPlacements[children[0]].translation)
    own = model.inertias[split_id]
    if position > 0.0:
        if not np.allclose(own.lever, 0.5 * tip, rtol=1e-6, atol=1e-9):
            raise InvalidParameter(
                f"flexible position on {after}",
                position,
                "splits the link as a uniform rod: its centre of mass must be "
                "at the middle of the segment to the next joint",
            )
        kept = _rod_part(own, 0.0, position, tip)
        moved = _rod_part(own, position, 1.0, tip)
        moved = pin.SE3(np.eye(3), position * tip).actInv(moved)
    else:
        if not armature > 0.0:
            raise InvalidParameter(
                "flexible armature", armature, "must be > 0 right after the joint"
            )
        kept, moved = pin.Inertia.Zero(), own
    joint_here = pin.SE3(np.eye(3), position * tip)

    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    new_id = {0: 0}
    passive_id = None
    for jid in range(1, model.njoints):
        parent = new_id[model.parents[jid]]
        placement = model.jointPlacements[jid]
        if model.parents[jid] == split_id:
            parent = passive_id
            placement = joint_here.actInv(placement)
        new = out.addJoint(parent, model.joints[jid], placement, names[jid])
        new_id[jid] = new
        out.appendBodyToJoint(
            new, kept if jid == split_id else model.inertias[jid], pin.SE3.Identity()
        )
        if jid == split_id:
            passive = getattr(pin, kind)()
            passive_id = out.addJoint(new, passive, joint_here, name)
            out.appendBodyToJoint(passive_id, moved, pin.SE3.Identity())
    _copy_joint_arrays(
        model, out, new_id, split_id, armature if position == 0.0 else None
    )
    _copy_frames(model, out, new_id, split_id, passive_id, position * tip, name)
    return out


class PassiveOrigin(NamedTuple):
    """Where a passive joint of :func:`with_passive_joint` sits, in URDF terms.

    Attributes:
        after: the joint it follows (its parent joint).
        xyz: its origin in ``after``'s frame [m].
        rpy: its orientation there (roll, pitch, yaw) [rad].
        axis: its axis in its own frame (a unit coordinate axis).
    """

    after: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]


def passive_origin(model: pin.Model, name: str) -> PassiveOrigin:
    """The URDF origin and axis of the passive joint ``name`` of ``model``.

    Raises:
        JointNotFound: no joint of that name.
    """
    names = list(model.names)
    if name not in names[1:]:
        raise JointNotFound(name, names[1:], "the model")
    jid = model.getJointId(name)
    placement = model.jointPlacements[jid]
    axis = [0.0, 0.0, 0.0]
    axis[_AXES[model.joints[jid].shortname()]] = 1.0
    return PassiveOrigin(
        names[model.parents[jid]],
        tuple(float(c) for c in placement.translation),
        tuple(float(c) for c in pin.rpy.matrixToRpy(placement.rotation)),
        tuple(axis),
    )


def beyond_passive(origin: PassiveOrigin, xyz, rpy) -> tuple[tuple, tuple]:
    """A child joint's URDF origin (in the split link's frame) in the passive joint's.

    Args:
        origin: the passive joint's (:func:`passive_origin`).
        xyz: the child joint's origin in the link's frame [m].
        rpy: its orientation there [rad].

    Returns:
        ``(xyz, rpy)`` of the same origin in the passive joint's frame.
    """
    passive = pin.SE3(pin.rpy.rpyToMatrix(*origin.rpy), np.array(origin.xyz))
    child = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.asarray(xyz, dtype=float))
    there = passive.actInv(child)
    return (
        tuple(float(c) for c in there.translation),
        tuple(float(c) for c in pin.rpy.matrixToRpy(there.rotation)),
    )


def _copy_joint_arrays(model, out, new_id, split_id, armature) -> None:
    """Limits, armature and friction of every joint; the passive joint's free."""
    for jid, new in new_id.items():
        if jid == 0:
            continue
        iq, iv = model.idx_qs[jid], model.idx_vs[jid]
        jq, jv = out.idx_qs[new], out.idx_vs[new]
        out.lowerPositionLimit[jq] = model.lowerPositionLimit[iq]
        out.upperPositionLimit[jq] = model.upperPositionLimit[iq]
        out.velocityLimit[jv] = model.velocityLimit[iv]
        out.effortLimit[jv] = model.effortLimit[iv]
        out.armature[jv] = model.armature[iv]
    if armature is not None:
        out.armature[out.idx_vs[new_id[split_id]]] = armature


def _copy_frames(model, out, new_id, split_id, passive_id, split_point, name) -> None:
    """Every frame of ``model``; those beyond the split move to the passive joint."""
    beyond = pin.SE3(np.eye(3), split_point)
    for jid in range(1, model.njoints):
        out.addJointFrame(new_id[jid])
        if jid == split_id:
            out.addJointFrame(passive_id)
    for frame in model.frames:
        if frame.type == pin.FrameType.JOINT or frame.name == "universe":
            continue
        joint, placement = new_id[frame.parentJoint], frame.placement
        along = float(placement.translation @ split_point)
        if (
            frame.parentJoint == split_id
            and frame.type != pin.FrameType.BODY
            and np.linalg.norm(split_point) > 0
            and along >= float(split_point @ split_point)
        ):
            joint, placement = passive_id, beyond.actInv(placement)
        parent_frame = model.frames[frame.parentFrame].name
        ids = [i for i, f in enumerate(out.frames) if f.name == parent_frame]
        out.addFrame(
            pin.Frame(frame.name, joint, ids[-1] if ids else 0, placement, frame.type),
            False,
        )


def passive_joint_stiffness(
    model: pin.Model,
    q: np.ndarray,
    joint: str,
    frequency: float,
    damping_ratio: float,
) -> tuple[float, float]:
    r"""Stiffness and damping that give a passive joint its first mode.

    Linearised at ``q`` with every other joint clamped, the joint is one
    degree of freedom, :math:`M_{pp}\ddot q_p + (k + \partial g_p/\partial
    q_p) q_p = 0`; for a mode at :math:`\omega = 2\pi f` and damping ratio
    :math:`\zeta`: :math:`k = \omega^2 M_{pp} - \partial g_p/\partial q_p`,
    :math:`d = 2\zeta\omega M_{pp}` (the gravity term by a central
    difference, step 1e-6 rad).

    Returns:
        ``(k, d)`` [N m/rad], [N m s/rad].

    Raises:
        InvalidParameter: the stiffness this needs is not positive.
    """
    data = model.createData()
    i = model.idx_vs[model.getJointId(joint)]
    mass = pin.crba(model, data, q)
    inertia = float(mass[i, i])
    h = 1e-6
    plus, minus = q.copy(), q.copy()
    plus[i] += h
    minus[i] -= h
    gravity_slope = (
        pin.computeGeneralizedGravity(model, data, plus)[i]
        - pin.computeGeneralizedGravity(model, data, minus)[i]
    ) / (2 * h)
    omega = 2.0 * np.pi * frequency
    k = omega**2 * inertia - gravity_slope
    if not k > 0:
        raise InvalidParameter(
            "flexible frequency_hz", frequency, "needs a negative stiffness here"
        )
    return float(k), float(2.0 * damping_ratio * omega * inertia)
