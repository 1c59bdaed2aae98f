"""``[plant]``: what the arm really is, beyond the nominal model.

Each effect is off unless its table is given; none of them reaches the
controllers' knowledge (the macro's and the mini's models stay nominal).
Joints and links are named as in the model; ``macro`` and ``mini`` name
every macro or mini joint at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class FrictionSettings:
    r"""``[plant.friction]``: viscous and smoothed Coulomb joint friction.

    :math:`\tau_f = b\,\dot q + F_c \tanh(\dot q / v_s)` on each joint.

    Attributes:
        viscous: b per joint (or ``macro``, ``mini``) [N m s/rad].
        coulomb: F_c per joint (or group) [N m].
        smoothing_velocity: v_s [rad/s], where the tanh reaches 76 % of F_c.
    """

    viscous: dict[str, float] = field(default_factory=dict)
    coulomb: dict[str, float] = field(default_factory=dict)
    smoothing_velocity: float = 0.01


@dataclass(frozen=True)
class ActuatorSettings:
    """``[plant.actuators]``: the mini's drives.

    Attributes:
        torque_limit: saturation per mini joint (or ``mini``) [N m]; none
            when empty.
        bandwidth_hz: first-order bandwidth of the current loop [Hz]; None
            for an instantaneous drive.
    """

    torque_limit: dict[str, float] = field(default_factory=dict)
    bandwidth_hz: float | None = None


@dataclass(frozen=True)
class ModelErrorSettings:
    """``[plant.model_error]``: the mini's links as they really are.

    Keys are link names; each change applies to the inertia carried by that
    link's joint.

    Attributes:
        mass_factor: factor on the link's mass.
        inertia_factor: factor on its rotational inertia about the centre of
            mass.
        com_offset: added to its centre of mass, in the link frame [m].
    """

    mass_factor: dict[str, float] = field(default_factory=dict)
    inertia_factor: dict[str, float] = field(default_factory=dict)
    com_offset: dict[str, tuple[float, float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class PayloadSettings:
    """``[plant.payload]``: an unknown load at the end-effector.

    Attributes:
        mass: [kg].
        com: its centre of mass in the end-effector frame [m].
        inertia: principal moments about its centre of mass, in the
            end-effector axes [kg m^2] (a point mass: zeros).
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FlexibleSettings:
    """``[plant.flexible]``: a passive elastic joint in the macro.

    The stiffness follows from the requested first mode, linearised at the
    initial configuration with the actuated joints clamped; the damping from
    the damping ratio. Neither controller knows the joint.

    Attributes:
        joint: the actuated macro joint it follows.
        position: where it sits along that joint's link, as a fraction of
            the way to the next joint: 0 right after the joint (series
            elasticity; the joint's motor side then keeps ``armature``), 0.5
            at the link's middle (the link is split as a uniform rod).
        frequency_hz: the first mode's frequency [Hz].
        damping_ratio: its damping ratio.
        armature: motor-side inertia of the joint when ``position = 0``
            [kg m^2].
    """

    joint: str
    frequency_hz: float
    damping_ratio: float = 0.02
    position: float = 0.5
    armature: float = 0.0


@dataclass(frozen=True)
class PlantSettings:
    """``[plant]``: the effects the nominal model leaves out (all off by default).

    Attributes:
        engine: what integrates the true arm: ``"pinocchio"`` (mmnn's plant,
            Pinocchio's ABA) or ``"mujoco"`` (the URDF loaded by MuJoCo,
            :mod:`mmnn.simulation.mujoco_plant`; the ``mujoco`` extra).
        friction: joint friction, macro and mini.
        actuators: the mini's drives (saturation, bandwidth).
        model_error: the mini's true link inertias.
        payload: an unknown end-effector load.
        flexible: a passive elastic joint in the macro.
    """

    engine: str = "pinocchio"
    friction: FrictionSettings | None = None
    actuators: ActuatorSettings | None = None
    model_error: ModelErrorSettings | None = None
    payload: PayloadSettings | None = None
    flexible: FlexibleSettings | None = None
