r"""A second plant: the arm's URDF loaded and evaluated by MuJoCo.

:class:`MujocoPlant` is a :class:`~mmnn.interfaces.Plant` whose dynamics
are MuJoCo's (PyPI ``mujoco``, the ``mujoco`` extra): it loads the arm's
URDF with MuJoCo's own parser and integrates it with mmnn's RK4 at the
scenario's step (MuJoCo's forward dynamics give the accelerations at each
stage). Run a scenario on it with ``[plant] engine = "mujoco"`` or
``mmnn run ... --engine mujoco``; everything outside the plant (controllers,
sensors, disturbances) is the same.

The URDF as MuJoCo reads it: the visual and collision geometry is stripped
(no ``package://`` mesh to open, no contact), static bodies are kept
(``fusestatic="false"``, so the task frame and ``tool0`` stay bodies) and a
site marks each frame the cell reads (the task frame, the mini's base).
Joint limits are not enforced (nor are they by the Pinocchio plant).

The plant's effects go to MuJoCo's own features:

- viscous friction and a passive joint's damping: joint ``damping``;
- Coulomb friction: joint ``frictionloss`` (MuJoCo's dry friction, solved
  by its constraint solver: not the Pinocchio plant's tanh, so the smoothing
  velocity has no counterpart and only its default is accepted);
- the mini's torque limits: ``motor`` actuators with a ``ctrlrange``;
- a flexible macro: a hinge inserted in the URDF with joint ``stiffness``
  and ``damping``, the motor side's ``armature``;
- model error and a payload: the inertias of the joints they change are
  the true model's (:mod:`mmnn.model.plant_model` makes the edits once).

A drive's bandwidth would be a state of MuJoCo's actuator dynamics, which
mmnn's RK4 on (q, v) does not integrate: it is refused
(:class:`~mmnn.errors.ScenarioError` naming the key), as is a model with
locked joints (MuJoCo would move them).

The privileged view (:class:`MujocoTruth`) answers from MuJoCo: the true
M, h, task Jacobian and :math:`\dot J v` (the sensor-limited floor), the
forward dynamics, a frame's motion (a base IMU). The oracle's coupling
residual (eqs. 5, 20) and the analysis of the log are evaluated on the same
arm's Pinocchio model (:attr:`MujocoTruth.model`) at MuJoCo's state: the
coupling is a property of the arm, which both engines load from one URDF.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import ConfigurationError, ModelLoadError, ScenarioError
from ..interfaces import Integrator
from ..model import MacroMiniModel
from ..model.plant_model import beyond_passive, passive_origin
from ..stacking import Stacked
from .integrators import RK4Integrator
from .plant import (
    JointFriction,
    MiniDrives,
    _rows,
    set_joint_layout,
    static_deflection,
)
from .truth import FullStateTruth

#: The Pinocchio plant's default smoothing velocity: the only one accepted.
_DEFAULT_SMOOTHING = JointFriction.__dataclass_fields__["smoothing_velocity"].default

#: Name of the site marking a frame the cell reads.
SITE_SUFFIX = "_site"


def _mujoco():
    try:
        import mujoco
    except ImportError as err:  # pragma: no cover - the extra is missing
        raise ConfigurationError(
            "[plant] engine = 'mujoco' needs MuJoCo: pip install 'mmnn[mujoco]'"
        ) from err
    return mujoco


def urdf_for_mujoco(urdf: Path, model: MacroMiniModel, passive: tuple[str, ...]) -> str:
    """The URDF text MuJoCo loads: no geometry, static bodies kept, passive hinges.

    Args:
        urdf: the arm's URDF file.
        model: the true model (the placement and axis of each passive joint).
        passive: names of the passive joints to insert (``<joint>_flex``
            after the actuated joint it follows).

    Raises:
        ModelLoadError: the file cannot be read.
        ScenarioError: a passive joint's link has more than its one child.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as err:
        raise ModelLoadError(urdf, f"MuJoCo's copy could not be read ({err})") from err
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for name in passive:
        _insert_passive(root, model, name)
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        fusestatic="false",
        discardvisual="true",
        balanceinertia="false",
        inertiafromgeom="false",
        angle="radian",
    )
    return ET.tostring(root, encoding="unicode")


def _insert_passive(root, model: MacroMiniModel, name: str) -> None:
    """Insert the passive hinge ``name`` where the true model has it."""
    origin = passive_origin(model.pinocchio_model, name)
    joints = {j.get("name"): j for j in root.iter("joint")}
    link = joints[origin.after].find("child").get("link")
    children = [j for j in root.iter("joint") if j.find("parent").get("link") == link]
    if len(children) != 1:
        raise ScenarioError(
            f"[plant.flexible] joint: {origin.after}'s link {link} carries "
            f"{len(children)} joints; the MuJoCo plant splits a link with one"
        )
    moved = f"{link}_flex"
    ET.SubElement(root, "link", name=moved)
    hinge = ET.SubElement(root, "joint", name=name, type="continuous")
    ET.SubElement(hinge, "parent", link=link)
    ET.SubElement(hinge, "child", link=moved)
    ET.SubElement(hinge, "origin", xyz=_text(origin.xyz), rpy=_text(origin.rpy))
    ET.SubElement(hinge, "axis", xyz=_text(origin.axis))
    child = children[0]
    child.find("parent").set("link", moved)
    element = child.find("origin")
    if element is None:
        element = ET.SubElement(child, "origin")
    xyz, rpy = beyond_passive(
        origin,
        [float(c) for c in element.get("xyz", "0 0 0").split()],
        [float(c) for c in element.get("rpy", "0 0 0").split()],
    )
    element.set("xyz", _text(xyz))
    element.set("rpy", _text(rpy))


def _text(values) -> str:
    """Numbers as a URDF attribute, to full precision."""
    return " ".join(repr(float(c)) for c in values)


class MujocoPlant(Stacked):
    """A macro-mini arm integrated on MuJoCo's dynamics, N environments at once.

    Built from the same description as :class:`~mmnn.simulation.ArmPlant`
    (the true model and its effects) plus the arm's URDF, which MuJoCo reads.

    Args:
        model: the true model; its joints are the actuated ones plus any
            ``passive`` joint (its ``urdf_path`` is the URDF MuJoCo loads).
        integrator: the fixed-step integrator (RK4 by default) over MuJoCo's
            accelerations.
        passive: names of passive elastic joints (not actuated, not read).
        stiffness: their stiffness k, (n_passive,) [N m/rad].
        damping: their damping d, (n_passive,) [N m s/rad].
        friction: friction on the actuated joints, or None.
        drives: the mini's drives (torque limits only), or None.
        inertia_from_model: joints whose bodies take the true model's
            inertia (those the model error, a payload or a split changed).

    Raises:
        ScenarioError: an effect MuJoCo's model cannot carry, naming its key.
    """

    shared = ("model_digest", "passive_names", "integrator_name")
    env_fields = (
        "q_full",
        "v_full",
        "a_prev",
        "tau_applied",
        "_tau_last",
        "_disturbance_last",
    )

    def __init__(
        self,
        model: MacroMiniModel,
        integrator: Integrator | None = None,
        passive: tuple[str, ...] = (),
        stiffness=(),
        damping=(),
        friction: JointFriction | None = None,
        drives: MiniDrives | None = None,
        inertia_from_model: tuple[str, ...] = (),
    ):
        mujoco = _mujoco()
        if model.urdf_path is None:
            raise ScenarioError(
                "[plant] engine = 'mujoco' loads the arm's URDF; this model has none"
            )
        if drives is not None and drives.bandwidth is not None:
            raise ScenarioError(
                "[plant.actuators] bandwidth_hz: the MuJoCo plant cannot map it (a "
                "drive lag is a state of MuJoCo's actuator dynamics, which RK4 on "
                "(q, v) does not integrate); remove it or use engine = 'pinocchio'"
            )
        if friction is not None and friction.smoothing_velocity != _DEFAULT_SMOOTHING:
            raise ScenarioError(
                "[plant.friction] smoothing_velocity: the MuJoCo plant cannot map "
                "it (its Coulomb friction is MuJoCo's frictionloss, which has no "
                "smoothing velocity)"
            )
        self.model = model
        self.integrator = integrator or RK4Integrator()
        self.integrator_name = self.integrator.name
        self.task_dim = model.task_dim
        set_joint_layout(self, model, passive)
        spec = mujoco.MjSpec.from_string(
            urdf_for_mujoco(model.urdf_path, model, self.passive_names)
        )
        self._check_joints(spec, model)
        self._set_effects(spec, model, stiffness, damping, friction)
        self._set_inertias(spec, model, inertia_from_model)
        self._add_sites(spec, model)
        self._add_actuators(spec, drives)
        spec.option.gravity = model.gravity
        self._mj = _compile(spec, model.urdf_path)
        self.xml = spec.to_xml()
        self.model_digest = hashlib.sha256(self.xml.encode()).hexdigest()
        m = self._mj
        joint = mujoco.mjtObj.mjOBJ_JOINT
        ids = [mujoco.mj_name2id(m, joint, n) for n in model.joint_names]
        self._qadr = m.jnt_qposadr[ids].copy()  # the full order in MuJoCo's qpos
        self._vadr = m.jnt_dofadr[ids].copy()
        self._site = mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_SITE, model.end_effector + SITE_SUFFIX
        )
        self._data = mujoco.MjData(m)
        self._stiffness = np.zeros(model.nv)
        self._stiffness[self._pas] = np.asarray(stiffness, dtype=float)
        self.n_env = 1
        self.q_full = np.zeros((1, model.nq))
        self.v_full = np.zeros((1, model.nv))
        self.a_prev = np.zeros((1, model.nv))
        self.tau_applied = np.zeros((1, self.nv))
        self._tau_last = np.zeros((1, self.nv))
        self._disturbance_last = np.zeros((1, self.nv))
        self._allocate()
        self.reset(np.zeros(self.nv), np.zeros(self.nv))

    # -- the MuJoCo model ----------------------------------------------------------

    def _check_joints(self, spec, model: MacroMiniModel) -> None:
        """MuJoCo's joints are the true model's, by name (no locked joint moves)."""
        names = {j.name for j in spec.joints}
        if names != set(model.joint_names):
            extra = sorted(names - set(model.joint_names))
            raise ScenarioError(
                f"[model] locked_joints: the MuJoCo plant moves every joint of the "
                f"URDF, and {', '.join(extra) or 'some'} are not the model's; lock "
                "none, or use engine = 'pinocchio'"
            )

    def _set_effects(self, spec, model, stiffness, damping, friction) -> None:
        """Joint damping, frictionloss, stiffness and armature; limits off."""
        mujoco = _mujoco()
        viscous = np.zeros(model.nv)
        coulomb = np.zeros(model.nv)
        if friction is not None:
            viscous[self._act] = friction.viscous
            coulomb[self._act] = friction.coulomb
        passive_k = np.zeros(model.nv)
        passive_d = np.zeros(model.nv)
        passive_k[self._pas] = np.asarray(stiffness, dtype=float)
        passive_d[self._pas] = np.asarray(damping, dtype=float)
        armature = model.armature
        for joint in spec.joints:
            i = model.joint_index(joint.name)
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            # linear damping and stiffness (MuJoCo's higher-order terms zero)
            joint.damping = [float(viscous[i] + passive_d[i]), 0.0, 0.0]
            joint.frictionloss = float(coulomb[i])
            joint.stiffness = [float(passive_k[i]), 0.0, 0.0]
            joint.springref = 0.0
            joint.armature = float(armature[i])

    def _set_inertias(self, spec, model, joints: tuple[str, ...]) -> None:
        """The bodies of ``joints`` carry the true model's inertia (fused)."""
        bodies = {b.name: b for b in spec.bodies}
        for name in joints:
            body = _joint_body(spec, name)
            mass, center, rotational = model.joint_inertia(name)
            if not mass > 0.0:
                raise ScenarioError(
                    "[plant.flexible] position: 0 (series elasticity) leaves "
                    f"{name}'s motor side its armature only, and MuJoCo refuses a "
                    "moving body without mass; use a position > 0 or engine = "
                    "'pinocchio'"
                )
            body.explicitinertial = True
            body.mass = mass
            body.ipos = center
            body.iquat = [1.0, 0.0, 0.0, 0.0]
            body.fullinertia = [
                rotational[0, 0],
                rotational[1, 1],
                rotational[2, 2],
                rotational[0, 1],
                rotational[0, 2],
                rotational[1, 2],
            ]
            for welded in _welded(body, bodies):  # already in the joint's inertia
                welded.explicitinertial = True
                welded.mass = 0.0
                welded.inertia = [0.0, 0.0, 0.0]
                welded.fullinertia = [np.nan] * 6  # unset: the diagonal above

    def _add_sites(self, spec, model: MacroMiniModel) -> None:
        """A site on the task frame's body, and on the flange at the mini's base."""
        names = {b.name for b in spec.bodies}
        if model.end_effector not in names:
            raise ScenarioError(
                f"[model] end_effector: {model.end_effector!r} is not a link of the "
                "URDF; the MuJoCo plant reads the task frame from a link's body"
            )
        site = spec.body(model.end_effector).add_site()
        site.name = model.end_effector + SITE_SUFFIX
        base_name = model.mini_base_frame + SITE_SUFFIX
        if model.mini_base_frame in names:  # a link of the URDF: its origin
            spec.body(model.mini_base_frame).add_site().name = base_name
            return
        # the frame mmnn adds: on the flange, where the mini's first joint sits,
        # as compiled (the URDF's rpy may be an alternative orientation there)
        mini_body = _joint_body(spec, model.mini_joints[0])
        placed = _compile(spec, model.urdf_path).body(mini_body.name)
        base = mini_body.parent.add_site()
        base.name = base_name
        base.pos = np.array(placed.pos)
        base.quat = np.array(placed.quat)

    def _add_actuators(self, spec, drives: MiniDrives | None) -> None:
        """A motor on every actuated joint; the mini's limited by its drives."""
        mujoco = _mujoco()
        limits = np.full(self.nv, np.inf)
        if drives is not None:
            limits[self.n_macro :] = drives.torque_limit
        for name, limit in zip(self.joint_names, limits, strict=True):
            motor = spec.add_actuator()
            motor.name = name + "_motor"
            motor.target = name
            motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
            motor.gainprm[0] = 1.0
            if np.isfinite(limit):
                motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                motor.ctrlrange = [-float(limit), float(limit)]
            else:
                motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

    def _allocate(self) -> None:
        n = self.n_env
        self._task = (np.empty((n, 3)), np.empty((n, 3)))
        self._disturbance = np.zeros((n, self.nv))  # held over the step in flight
        self._no_passive = np.zeros((n, 0))
        self._jac = np.empty((3, self._mj.nv))
        self._split()

    # -- state -----------------------------------------------------------------------

    def reset(self, q0, v0, passive_q0=None) -> None:
        """Set the actuated state to (q0, v0); passive joints at rest.

        Args:
            q0: actuated joint positions, (nv,) or (N, nv) [rad].
            v0: actuated joint velocities, (nv,) or (N, nv) [rad/s].
            passive_q0: passive joint deflections [rad]; their static
                equilibrium at (q0, v0 = 0) by default.
        """
        n, nq = self.n_env, self.model.nq
        q0 = _rows(q0, n, self.nv, "q0")
        v0 = _rows(v0, n, self.nv, "v0")
        self.q_full = np.zeros((n, nq))
        self.v_full = np.zeros((n, self.model.nv))
        self.q_full[:, self._act] = q0
        self.v_full[:, self._act] = v0
        for e in range(n if len(self._pas) else 0):
            if passive_q0 is None:
                q = self.q_full[e].copy()
                self.q_full[e, self._pas] = static_deflection(
                    self._gravity,
                    self._gravity_derivative,
                    q,
                    self._pas,
                    self._stiffness[self._pas],
                    self.passive_names,
                )
            else:
                self.q_full[e, self._pas] = passive_q0
        self._split()
        self.tau_applied = np.zeros((n, self.nv))
        self._tau_last = np.zeros((n, self.nv))
        self._disturbance_last = np.zeros((n, self.nv))
        self.a_prev = np.zeros((n, self.model.nv))

    def _split(self) -> None:
        self.q = self.q_full[:, self._act]
        self.v = self.v_full[:, self._act]

    @property
    def deflection(self) -> np.ndarray:
        """The passive joints' positions, (N, n_passive) [rad]."""
        return self.q_full[:, self._pas]

    def _load(self, q_full, v_full) -> None:
        """One environment's full state into MuJoCo's data."""
        d = self._data
        d.qpos[self._qadr] = q_full
        d.qvel[self._vadr] = v_full

    def _gravity(self, q_full: np.ndarray) -> np.ndarray:
        """MuJoCo's generalised gravity torque at ``q_full`` (full order) [N m]."""
        mujoco = _mujoco()
        self._load(q_full, np.zeros(self.model.nv))
        mujoco.mj_fwdPosition(self._mj, self._data)
        mujoco.mj_fwdVelocity(self._mj, self._data)
        return self._data.qfrc_bias[self._vadr].copy()

    def _gravity_derivative(self, q_full: np.ndarray) -> np.ndarray:
        """Its derivative by central differences (step 1e-6 rad)."""
        n, h = q_full.size, 1e-6
        out = np.empty((n, n))
        for j in range(n):
            plus, minus = q_full.copy(), q_full.copy()
            plus[j] += h
            minus[j] -= h
            out[:, j] = (self._gravity(plus) - self._gravity(minus)) / (2.0 * h)
        return out

    def task_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True end-point position (N, m) [m] and velocity (N, m) [m/s].

        The task frame's site in MuJoCo; views of the plant's buffers,
        refreshed at every call.
        """
        mujoco = _mujoco()
        m, d, jac = self._mj, self._data, self._jac
        x, xd = self._task
        for e in range(self.n_env):
            self._load(self.q_full[e], self.v_full[e])
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, jac, None, self._site)
            x[e] = d.site_xpos[self._site]
            xd[e] = jac @ d.qvel
        return x[:, : self.task_dim], xd[:, : self.task_dim]

    # -- one step ----------------------------------------------------------------------

    def step(
        self, command: np.ndarray, disturbance: np.ndarray, dt: float
    ) -> np.ndarray:
        """Advance by ``dt`` with the command and the disturbance held.

        The command drives the motors (the mini's clipped to their limits),
        the disturbance is an applied joint torque.

        Returns:
            The actuated joints' accelerations at the start of the step,
            (N, nv) [rad/s^2].
        """
        self._disturbance = disturbance
        command = np.array(command, dtype=float)
        self.q_full, self.v_full, a = self.integrator.step(
            self._accel, self.q_full, self.v_full, command, dt
        )
        self._tau_last, self._disturbance_last = command, self._disturbance
        self.a_prev = a
        self._split()
        return a[:, self._act]

    def _accel(self, q, v, command, out) -> None:
        """MuJoCo's joint accelerations of every row, motors at ``command``."""
        mujoco = _mujoco()
        m, d = self._mj, self._data
        for e in range(q.shape[0]):
            self._load(q[e], v[e])
            d.ctrl[:] = command[e]
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[self._vadr[self._act]] = self._disturbance[e]
            mujoco.mj_forward(m, d)
            out[e] = d.qacc[self._vadr]
            self.tau_applied[e] = d.actuator_force

    @property
    def truth(self) -> MujocoTruth:
        """What a privileged observer may ask of this plant (:class:`MujocoTruth`)."""
        return MujocoTruth(self)


def _welded(body, bodies: dict) -> list:
    """The bodies fixed to ``body`` (no joint between them), recursively."""
    out = []
    for child in bodies.values():
        if child.parent is not None and child.parent.name == body.name:
            if not child.joints:
                out.append(child)
                out.extend(_welded(child, bodies))
    return out


class MujocoTruth(FullStateTruth):
    r"""The privileged view of a :class:`MujocoPlant`: its terms from MuJoCo.

    The state, the passive joints and the coupling residual are
    :class:`~mmnn.simulation.truth.FullStateTruth`'s (the coupling on the
    arm's Pinocchio model, :attr:`model`, at MuJoCo's state); M, h, J,
    :math:`\dot J v`, the forward dynamics and a frame's motion are
    MuJoCo's.

    Args:
        plant: the plant.
    """

    def dynamics_rows(self, q_full, v_full, rows: slice, out: tuple) -> None:
        r"""MuJoCo's M, h, task J and :math:`\dot J v` at each row's full state.

        The bias h is every force but the motors' and the disturbance's:
        MuJoCo's bias (Coriolis, centrifugal, gravity) less its passive
        forces (damping, springs) and its friction-loss constraint forces.
        """
        mujoco = _mujoco()
        plant = self.plant
        m, d = plant._mj, plant._data
        mass, bias, jac, jdv = out
        k, va = plant.task_dim, plant._vadr
        full = np.empty((m.nv, m.nv))
        jacp, jdot = np.empty((3, m.nv)), np.empty((3, m.nv))
        for r in range(q_full.shape[0]):
            plant._load(q_full[r], v_full[r])
            d.ctrl[:] = 0.0
            d.qfrc_applied[:] = 0.0
            mujoco.mj_forward(m, d)
            mujoco.mj_fullM(m, d, full)
            mass[r] = full[np.ix_(va, va)]
            bias[r] = (d.qfrc_bias - d.qfrc_passive - d.qfrc_constraint)[va]
            mujoco.mj_jacSite(m, d, jacp, None, plant._site)
            body = int(m.site_bodyid[plant._site])
            mujoco.mj_jacDot(m, d, jdot, None, d.site_xpos[plant._site], body)
            jac[r] = jacp[:k][:, va]
            jdv[r] = (jdot @ d.qvel)[:k]

    def forward_dynamics_rows(self, q_full, v_full, tau_full, rows: slice, out) -> None:
        """MuJoCo's joint accelerations for full joint torques (no motor limits)."""
        mujoco = _mujoco()
        plant = self.plant
        m, d, va = plant._mj, plant._data, plant._vadr
        for r in range(q_full.shape[0]):
            plant._load(q_full[r], v_full[r])
            d.ctrl[:] = 0.0
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[va] = tau_full[r]
            mujoco.mj_forward(m, d)
            out[r] = d.qacc[va]

    def base_motion(self, frame: str):
        """Acceleration (world), angular velocity (frame axes), rotation of a frame.

        The motion now of every environment under the torque held over the
        last step (zero acceleration before the first step), from MuJoCo's
        site on the frame; (N, 3), (N, 3), (N, 3, 3).
        """
        mujoco = _mujoco()
        plant = self.plant
        m, d = plant._mj, plant._data
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, frame + SITE_SUFFIX)
        if site < 0:
            raise ConfigurationError(
                f"the MuJoCo plant has no site on frame {frame!r} (it marks the task "
                "frame and the mini's base)"
            )
        n = plant.n_env
        acc, omega, rot = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        six = np.empty(6)
        gravity = np.asarray(m.opt.gravity)
        for e in range(n):
            plant._load(plant.q_full[e], plant.v_full[e])
            d.ctrl[:] = plant._tau_last[e]
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[plant._vadr[plant._act]] = plant._disturbance_last[e]
            mujoco.mj_forward(m, d)
            if not (np.any(plant._tau_last[e]) or np.any(plant._disturbance_last[e])):
                d.qacc[:] = 0.0
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, site, six, 0)
            acc[e] = six[3:] + gravity  # MuJoCo's includes -gravity
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, six, 1)
            omega[e] = six[:3]
            rot[e] = d.site_xmat[site].reshape(3, 3)
        return acc, omega, rot


def _compile(spec, urdf: Path):
    """MuJoCo's model of ``spec``.

    Raises:
        ModelLoadError: MuJoCo refuses it (its message names the element).
    """
    try:
        return spec.compile()
    except ValueError as err:
        raise ModelLoadError(urdf, f"MuJoCo refused it ({err})") from err


def _joint_body(spec, joint: str):
    """The body a joint moves."""
    return next(b for b in spec.bodies if any(j.name == joint for j in b.joints))
