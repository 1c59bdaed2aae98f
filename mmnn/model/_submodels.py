"""Cut a macro-mini Pinocchio model into the parts each controller may know.

The macro's controller knows the macro's own links (not the mini it carries);
the mini's controller knows the mini as a fixed-base arm and where its base
sits, i.e. the macro's kinematics without any inertia. These helpers build
those Pinocchio models from the full one.
"""

from __future__ import annotations

from collections.abc import Sequence

import pinocchio as pin


def macro_own_model(
    model: pin.Model, macro_joint_ids: Sequence[int], mini_joint_ids: Sequence[int]
) -> pin.Model:
    """Macro chain with only its own link inertias (the mini removed).

    ``buildReducedModel`` merges the locked mini's bodies into the last macro
    body; the macro's own inertias are restored from the full model so that
    the result ignores the mass the macro carries, as an industrial
    controller does.
    """
    reduced = pin.buildReducedModel(model, list(mini_joint_ids), pin.neutral(model))
    for jid in macro_joint_ids:
        reduced.inertias[reduced.getJointId(model.names[jid])] = model.inertias[jid]
    return reduced


def mini_on_massless_mount(
    model: pin.Model, macro_joint_ids: Sequence[int]
) -> pin.Model:
    """The mini's own model, carried by the macro's chain stripped of inertia.

    Every macro body (and the base) gets zero inertia; the mini's bodies keep
    theirs. Evaluated with zero macro velocity, this is the mini as a
    fixed-base arm placed at the flange pose that the macro's joint readings
    give: its mass matrix block, nonlinear effects (with gravity as seen in
    the flange frame) and world-frame Jacobians are exactly those of the
    mini alone, and nothing in it depends on the macro's masses.
    """
    mounted = pin.Model(model)
    mounted.inertias[0] = pin.Inertia.Zero()
    for jid in macro_joint_ids:
        mounted.inertias[jid] = pin.Inertia.Zero()
    return mounted


def ancestors(model: pin.Model, jid: int) -> list[int]:
    """Joint indices from ``jid``'s parent up to (excluding) the universe."""
    chain = []
    parent = model.parents[jid]
    while parent != 0:
        chain.append(parent)
        parent = model.parents[parent]
    return chain
