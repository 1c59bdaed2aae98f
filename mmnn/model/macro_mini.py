r"""The full macro-mini model: the plant's physics, on Pinocchio.

This module and its siblings in :mod:`mmnn.model` are the only code in mmnn
that calls Pinocchio. Everything else receives numbers.

The full model (eq. 1) is what the simulator integrates and what the oracle
and the tests may use. Controllers never see it: the macro controller gets
:meth:`MacroMiniModel.macro_knowledge`, the mini controller
:meth:`MacroMiniModel.mini_knowledge`.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..errors import FrameNotFound, InvalidParameter, JointNotFound
from . import _native, _submodels
from ._coupling import (
    CouplingResidual,
    CouplingWorkspace,
    coupling_residual,
    coupling_rows,
)
from .loading import load_urdf_model
from .macro import MacroModel
from .mini import MiniModel

#: Name of the frame at the mini's base (added to every model).
MINI_BASE_FRAME = "mini_base"

#: Task-space axes by name: world x, y, z rows of the linear Jacobian.
TASKS: dict[str, tuple[int, ...]] = {"xy": (0, 1), "xyz": (0, 1, 2)}


#: The frame convention of every ABA call on the true arm: world, the one
#: Pinocchio's batched ``abaInParallel`` (the simulator's plant) uses, so
#: that a single evaluation and the plant's integrate the same arithmetic,
#: bit for bit (the two conventions agree to rounding).
ABA_CONVENTION = pin.Convention.WORLD


class MacroMiniModel:
    """A macro arm carrying a mini arm, loaded into Pinocchio.

    Joints are split into macro joints (first in the chain) and mini joints
    (the subtree carried by the last macro joint, the *flange*). The task is
    the world-frame position of the ``end_effector`` frame, restricted to
    the axes of ``task`` (``"xy"`` for the planar arm, ``"xyz"`` in 3-D).

    Attributes:
        nq: configuration size.
        nv: velocity size (equal to ``nq``: 1-DOF joints only).
        n_macro: number of macro joints (indices ``0 .. n_macro-1``).
        n_mini: number of mini joints (indices ``n_macro .. nv-1``).
        task_dim: task dimension m.
        joint_names: all joint names in state order.
        macro_joints: macro joint names.
        mini_joints: mini joint names.
        end_effector: task frame name.
        mini_base_frame: the frame fixed to the flange at the mini's first
            joint (where a base IMU sits).
        task: task name (``"xy"`` or ``"xyz"``).
        urdf_path: file the model was read from, if any.
        lower_limits: joint lower limits [rad].
        upper_limits: joint upper limits [rad].
    """

    def __init__(
        self,
        model: pin.Model,
        macro_joints: Sequence[str],
        mini_joints: Sequence[str],
        end_effector: str = "end_effector",
        task: str = "xy",
        urdf_path: str | Path | None = None,
    ):
        model = pin.Model(model)  # frames are added below; the caller's stays as is
        self._model = model
        self.urdf_path = Path(urdf_path) if urdf_path is not None else None
        self.task = task
        if task not in TASKS:
            raise InvalidParameter("task", task, f"must be one of {', '.join(TASKS)}")
        # every task is a prefix of (x, y, z): slicing [:m] selects its rows
        self.task_dim = len(TASKS[task])
        macro_ids, mini_ids = self._check_joints(list(macro_joints), list(mini_joints))
        self.n_macro = len(macro_ids)
        self.n_mini = len(mini_ids)
        self.nq = model.nq
        self.nv = model.nv
        self.joint_names = tuple(model.names[1:])
        self.macro_joints = tuple(model.names[j] for j in macro_ids)
        self.mini_joints = tuple(model.names[j] for j in mini_ids)
        self.end_effector = end_effector
        self.mini_base_frame = self._add_mini_base_frame(macro_ids[-1], mini_ids)
        self._ee = self._check_end_effector(end_effector, mini_ids)
        if self.task_dim > self.n_mini:
            raise InvalidParameter(
                "task",
                task,
                f"task dimension {self.task_dim} exceeds the mini's "
                f"{self.n_mini} joint(s); the mini cannot hold that task alone",
            )
        self._macro_ids = macro_ids
        self._mini_ids = mini_ids
        self._data = model.createData()
        self.lower_limits = np.array(model.lowerPositionLimit, dtype=float)
        self.upper_limits = np.array(model.upperPositionLimit, dtype=float)
        self._macro_knowledge: MacroModel | None = None
        self._mini_knowledge: MiniModel | None = None
        self._zeros = np.zeros(self.nv)
        self._coupling_work: CouplingWorkspace | None = None

    # -- construction --------------------------------------------------------

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        macro_joints: Sequence[str],
        mini_joints: Sequence[str],
        end_effector: str = "end_effector",
        task: str = "xy",
        locked_joints: Mapping[str, float] | None = None,
    ) -> MacroMiniModel:
        """Load a macro-mini arm from a URDF.

        Args:
            path: URDF file, or the name of one shipped in ``urdf/``.
            macro_joints: names of the macro's joints.
            mini_joints: names of the mini's joints.
            end_effector: name of the task frame (on the mini).
            task: ``"xy"`` (planar) or ``"xyz"``.
            locked_joints: other movable joints, held at the given
                positions [rad] (e.g. a gripper's fingers).

        Raises:
            ModelLoadError: the URDF is missing or malformed.
            JointNotFound: a joint name is not in the URDF.
            FrameNotFound: ``end_effector`` is not a frame of the URDF.
            InvalidParameter: the joint split is inconsistent.
        """
        model, resolved = load_urdf_model(path)
        if locked_joints:
            model = lock_joints(model, locked_joints)
        return cls(model, macro_joints, mini_joints, end_effector, task, resolved)

    def _check_joints(
        self, macro: list[str], mini: list[str]
    ) -> tuple[list[int], list[int]]:
        model = self._model
        names = list(model.names[1:])
        if not macro:
            raise InvalidParameter("macro_joints", macro, "list at least one joint")
        if not mini:
            raise InvalidParameter("mini_joints", mini, "list at least one joint")
        for name in macro + mini:
            if name not in names:
                raise JointNotFound(name, names, "the model")
        for name in set(macro + mini):
            if (macro + mini).count(name) > 1:
                raise InvalidParameter(
                    "joints", name, "listed more than once in macro_joints/mini_joints"
                )
        unassigned = [n for n in names if n not in macro and n not in mini]
        if unassigned:
            raise InvalidParameter(
                "joints",
                unassigned,
                "these movable joints are neither macro nor mini joints; "
                "list them or lock them (locked_joints={name: position})",
            )
        for name in names:
            jid = model.getJointId(name)
            if model.nqs[jid] != 1 or model.nvs[jid] != 1:
                raise InvalidParameter(
                    f"joint {name!r}",
                    model.joints[jid].shortname(),
                    "only 1-DOF joints with nq = nv = 1 are supported "
                    "(use 'revolute' with limits, not 'continuous')",
                )
        macro_ids = sorted(model.getJointId(n) for n in macro)
        mini_ids = sorted(model.getJointId(n) for n in mini)
        if [model.idx_vs[j] for j in macro_ids] != list(range(len(macro_ids))):
            raise InvalidParameter(
                "macro_joints", macro, "macro joints must come first in the chain"
            )
        # The macro is a chain from the base; the mini hangs off its last joint.
        for position, jid in enumerate(macro_ids):
            if _submodels.ancestors(model, jid) != macro_ids[:position][::-1]:
                raise InvalidParameter(
                    "macro_joints", macro, "macro joints must form a serial chain"
                )
        flange = macro_ids[-1]
        for jid in mini_ids:
            if flange not in _submodels.ancestors(model, jid):
                raise InvalidParameter(
                    "mini_joints",
                    model.names[jid],
                    f"is not carried by the last macro joint {model.names[flange]!r}",
                )
            if model.parents[jid] not in mini_ids and model.parents[jid] != flange:
                raise InvalidParameter(
                    "mini_joints", model.names[jid], "parent is neither mini nor flange"
                )
        return macro_ids, mini_ids

    def _add_mini_base_frame(self, flange: int, mini_ids: list[int]) -> str:
        """A frame fixed to the flange where the mini's first joint sits.

        What an IMU mounted at the mini's base measures the motion of.
        """
        model = self._model
        name = MINI_BASE_FRAME
        if name in [frame.name for frame in model.frames]:
            return name
        root = next(j for j in mini_ids if model.parents[j] == flange)
        parent_frame = model.getFrameId(model.names[flange], pin.FrameType.JOINT)
        frame = pin.Frame(
            name,
            flange,
            parent_frame,
            model.jointPlacements[root],
            pin.FrameType.OP_FRAME,
        )
        model.addFrame(frame, False)
        return name

    def _check_end_effector(self, name: str, mini_ids: list[int]) -> int:
        frames = [frame.name for frame in self._model.frames]
        if name not in frames:
            raise FrameNotFound(name, frames, "the model")
        fid = self._model.getFrameId(name)
        if self._model.frames[fid].parentJoint not in mini_ids:
            raise InvalidParameter(
                "end_effector", name, "the task frame must be carried by the mini"
            )
        return fid

    # -- knowledge boundaries ------------------------------------------------

    def macro_knowledge(self) -> MacroModel:
        """What the macro's (closed) controller knows: its own links only."""
        if self._macro_knowledge is None:
            own = _submodels.macro_own_model(
                self._model, self._macro_ids, self._mini_ids
            )
            self._macro_knowledge = MacroModel(own)
        return self._macro_knowledge

    def mini_knowledge(self) -> MiniModel:
        """What the mini controller knows: its own model, placed on the flange."""
        if self._mini_knowledge is None:
            mounted = _submodels.mini_on_massless_mount(self._model, self._macro_ids)
            self._mini_knowledge = MiniModel(
                mounted, self.n_macro, self.end_effector, self.task_dim
            )
        return self._mini_knowledge

    # -- state helpers -------------------------------------------------------

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split a joint vector into its macro and mini parts."""
        x = as_vector(x, self.nv, "joint vector")
        return x[: self.n_macro].copy(), x[self.n_macro :].copy()

    def joint_index(self, name: str) -> int:
        """State index of a joint.

        Raises:
            JointNotFound: no joint of that name.
        """
        if name not in self.joint_names:
            raise JointNotFound(name, self.joint_names, "the model")
        return self.joint_names.index(name)

    def joint_inertia(self, name: str) -> tuple[float, np.ndarray, np.ndarray]:
        """The inertia joint ``name`` carries, in the joint's frame.

        Returns:
            Its mass [kg], centre of mass (3,) [m] and rotational inertia
            about the centre of mass (3, 3) [kg m^2].

        Raises:
            JointNotFound: no joint of that name.
        """
        self.joint_index(name)
        inertia = self._model.inertias[self._model.getJointId(name)]
        return (
            float(inertia.mass),
            np.array(inertia.lever, dtype=float),
            np.array(inertia.inertia, dtype=float),
        )

    @property
    def armature(self) -> np.ndarray:
        """Motor-side inertia added to each joint's diagonal, (nv,) [kg m^2]."""
        return np.array(self._model.armature, dtype=float)

    @property
    def pinocchio_model(self) -> pin.Model:
        """The underlying Pinocchio model (shared, not a copy: do not modify)."""
        return self._model

    @property
    def gravity(self) -> np.ndarray:
        """World gravity vector [m/s^2]."""
        return np.array(self._model.gravity.linear)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame of the model."""
        return tuple(frame.name for frame in self._model.frames)

    # -- full-model dynamics (checked) ----------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix M(q) of eq. (1), by CRBA, (nv, nv)."""
        q = self._q(q)
        mass = pin.crba(self._model, self._data, q)
        return np.triu(mass) + np.triu(mass, 1).T

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """C(q, v) of eq. (1) plus gravity torque, (nv,) [N m]."""
        return pin.nonLinearEffects(
            self._model, self._data, self._q(q), self._v(v)
        ).copy()

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Joint accelerations by ABA, (nv,) [rad/s^2]."""
        tau = as_vector(tau, self.nv, "tau")
        return self.forward_dynamics_unchecked(self._q(q), self._v(v), tau)

    def forward_dynamics_unchecked(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """:meth:`forward_dynamics` without input checks (integrator path)."""
        return pin.aba(self._model, self._data, q, v, tau, ABA_CONVENTION)

    def forward_dynamics_function(self):
        """``accel(q, v, tau)`` for integrators: ABA bound to this model's data.

        The same as :meth:`forward_dynamics_unchecked` without the Python
        method call in between (four calls per RK4 step).
        """
        return functools.partial(
            pin.aba, self._model, self._data, convention=ABA_CONVENTION
        )

    def forward_dynamics_rows(self, q, v, tau, out) -> None:
        """ABA (eq. 1) at each row of ``q`` (N, nq), ``v``, ``tau`` (N, nv).

        One call of the compiled helper when it is available, else one
        :meth:`forward_dynamics_unchecked` per row; the same numbers.
        """
        rows = _native.ROWS
        if rows is not None:
            rows.aba_rows(self._model, self._data, q, v, tau, out)
            return
        for e in range(q.shape[0]):
            out[e] = self.forward_dynamics_unchecked(q[e], v[e], tau[e])

    def batch_forward_dynamics_function(self, size: int):
        """``accel(q, v, tau, out)`` for a batch of up to ``size`` environments.

        The compiled helper's ``aba_rows`` when it is available (see
        :mod:`mmnn.model._native`), else Pinocchio's ``abaInParallel`` (one
        thread) over a ``ModelPool`` of this model: row e of the (N, nv)
        arrays ``q``, ``v``, ``tau`` is environment e, its accelerations go
        to row e of ``out`` [rad/s^2]. Each row is the same ABA, bit for bit, as
        :meth:`forward_dynamics_function` (both in :data:`ABA_CONVENTION`).
        """
        rows = _native.ROWS
        if rows is not None:  # every row in one call of the compiled helper
            return functools.partial(rows.aba_rows, self._model, self._data)
        if int(size) <= 1:  # one environment: the same ABA, without the pool
            aba, model, data = pin.aba, self._model, self._data

            def one(q, v, tau, out):
                out[0] = aba(model, data, q[0], v[0], tau[0], ABA_CONVENTION)

            return one
        pool = pin.ModelPool(self._model, int(size))
        parallel = pin.abaInParallel

        def accel(q, v, tau, out):
            parallel(1, pool, q.T, v.T, tau.T, out.T)

        return accel

    def digest(self) -> str:
        """SHA-256 of the serialised Pinocchio model: equal arms, equal digests."""
        return hashlib.sha256(pickle.dumps(self._model)).hexdigest()

    def task_position(self, q) -> np.ndarray:
        """World-frame end-point position on the task axes, (m,) [m]."""
        q = self._q(q)
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._ee].translation[: self.task_dim].copy()

    def task_state_unchecked(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """End-point position [m] and velocity [m/s] on the task axes."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, v)
        placement = pin.updateFramePlacement(model, data, self._ee)
        velocity = pin.getFrameVelocity(model, data, self._ee, pin.LOCAL_WORLD_ALIGNED)
        return placement.translation[: self.task_dim], velocity.linear[: self.task_dim]

    def task_states(
        self, q: np.ndarray, v: np.ndarray, out=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`task_state_unchecked` at each row: (N, m) [m] and (N, m) [m/s].

        One call of the compiled helper (:mod:`mmnn.model._native`) when it is
        available, else one call per row; the same numbers either way.

        Args:
            q: joint positions, (N, nq) [rad], C-contiguous.
            v: joint velocities, (N, nv) [rad/s], C-contiguous.
            out: ``(x, xd)`` (N, 3) buffers to write into (the returned
                arrays are then their first m columns); new ones by default.
        """
        n, m = q.shape[0], self.task_dim
        x, xd = out if out is not None else (np.empty((n, 3)), np.empty((n, 3)))
        rows = _native.ROWS
        if rows is not None:
            rows.task_states(self._model, self._data, self._ee, q, v, x, xd)
        else:
            for e in range(n):
                x[e, :m], xd[e, :m] = self.task_state_unchecked(q[e], v[e])
        return x[:, :m], xd[:, :m]

    def task_state(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """End-point position (m,) [m] and velocity (m,) [m/s], world frame."""
        return self.task_state_unchecked(self._q(q), self._v(v))

    def dynamics_rows(self, q: np.ndarray, v: np.ndarray, out: tuple) -> None:
        r"""M, the nonlinear effects, task Jacobian and :math:`\dot J v` at many states.

        One pass of Pinocchio's ``computeAllTerms`` per row (M, nle and the
        joint Jacobians; the bias accelerations give :math:`\dot J v`): all
        rows in one call of the compiled helper when it is available.

        Args:
            q: joint positions, (T, nq) [rad].
            v: joint velocities, (T, nv) [rad/s].
            out: ``(mass (T, nv, nv) [kg m^2], nle (T, nv) [N m], jacobian
                (T, m, nv) [m/rad], jdv (T, m) [m/s^2])``, written.
        """
        model, data, frame, m = self._model, self._data, self._ee, self.task_dim
        mass, nle, jac, jdv = out
        rows = _native.ROWS
        if rows is not None:  # the same calls, every row in one
            rows.dynamics_rows(model, data, frame, m, q, v, mass, nle, jac, jdv)
            return
        world = pin.LOCAL_WORLD_ALIGNED
        for r in range(q.shape[0]):
            pin.computeAllTerms(model, data, q[r], v[r])
            upper = data.M
            mass[r] = np.triu(upper) + np.triu(upper, 1).T
            nle[r] = data.nle
            jac[r] = pin.getFrameJacobian(model, data, frame, world)[:m]
            jdv[r] = pin.getFrameClassicalAcceleration(
                model, data, frame, world
            ).linear[:m]

    def task_jacobian(self, q) -> np.ndarray:
        """World-aligned task Jacobian, (m, nv) [m/rad]."""
        q = self._q(q)
        jac = pin.computeFrameJacobian(
            self._model, self._data, q, self._ee, pin.LOCAL_WORLD_ALIGNED
        )
        return jac[: self.task_dim].copy()

    def task_jacobian_dot_times_v(self, q, v) -> np.ndarray:
        r""":math:`\dot J v` of the end-point, world axes, (m,) [m/s^2]."""
        q, v = self._q(q), self._v(v)
        pin.forwardKinematics(self._model, self._data, q, v, self._zeros)
        acc = pin.getFrameClassicalAcceleration(
            self._model, self._data, self._ee, pin.LOCAL_WORLD_ALIGNED
        )
        return acc.linear[: self.task_dim].copy()

    def flange_position(self, q) -> np.ndarray:
        """World position of the flange: where the mini's first joint sits [m].

        That is the frame of the mini's first joint, carried by the macro; it
        moves only with the macro joints.
        """
        q = self._q(q)
        pin.forwardKinematics(self._model, self._data, q)
        first = self._mini_ids[0]
        parent = self._model.parents[first]
        placement = self._data.oMi[parent] * self._model.jointPlacements[first]
        return placement.translation.copy()

    def frame_placement(self, q, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (3, 3) and position (3,) [m] of a frame.

        Raises:
            FrameNotFound: no frame of that name.
        """
        if frame not in self.frame_names:
            raise FrameNotFound(frame, self.frame_names, "the model")
        q = self._q(q)
        pin.framesForwardKinematics(self._model, self._data, q)
        placement = self._data.oMf[self._model.getFrameId(frame)]
        return placement.rotation.copy(), placement.translation.copy()

    def frame_motion(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, frame: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A frame's motion: what an IMU rigidly mounted on it measures from.

        Args:
            q: joint positions [rad].
            v: joint velocities [rad/s].
            a: joint accelerations [rad/s^2].
            frame: the frame's name.

        Returns:
            ``(acceleration, angular_velocity, rotation)``: the classical
            acceleration of its origin in world axes (3,) [m/s^2], its
            angular velocity in its own axes (3,) [rad/s], and its
            orientation (3, 3) (frame to world).

        Raises:
            FrameNotFound: no frame of that name.
        """
        if frame not in self.frame_names:
            raise FrameNotFound(frame, self.frame_names, "the model")
        model, data = self._model, self._data
        fid = model.getFrameId(frame)
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacement(model, data, fid)
        acc = pin.getFrameClassicalAcceleration(
            model, data, fid, pin.LOCAL_WORLD_ALIGNED
        )
        omega = pin.getFrameVelocity(model, data, fid, pin.LOCAL).angular
        return acc.linear.copy(), omega.copy(), data.oMf[fid].rotation.copy()

    def gravity_torque(self, q) -> np.ndarray:
        """Generalised gravity torque g(q), (nv,) [N m]."""
        return pin.computeGeneralizedGravity(self._model, self._data, self._q(q)).copy()

    def gravity_torque_derivative(self, q) -> np.ndarray:
        """dg/dq, (nv, nv) [N m/rad]."""
        return pin.computeGeneralizedGravityDerivatives(
            self._model, self._data, self._q(q)
        ).copy()

    # -- the coupling (for the oracle and the tests) ---------------------------

    def coupling_residual(self, q, v, a_macro) -> CouplingResidual:
        r"""The task-space coupling the mini's model misses (eqs. 5, 20).

        With the mini controller (eq. 17) applied, the end-point obeys
        :math:`\ddot x = a_{des} + NN - r`, where
        :math:`a_{des} = \ddot x_r + K_d\dot e + K_p e` and

        .. math::

            r = J_2 M_{22}^{-1}\left(M_{21}\ddot\theta_1 + \Delta C\right)
                - J_1\ddot\theta_1
                - \left(\dot J\dot\theta - \dot J\dot\theta|_{\dot\theta_1=0}\right),

        with :math:`\Delta C = C_2(\theta,\dot\theta) - \tilde C_2` the
        nonlinear effects the mini's model (macro still) lacks. The first term
        is eq. (20)'s right-hand side mapped to task space.

        Args:
            q: joint positions, (nv,) [rad].
            v: joint velocities, (nv,) [rad/s].
            a_macro: macro joint accelerations, (n_macro,) [rad/s^2].

        Returns:
            The :class:`CouplingResidual` terms, each (m,) [m/s^2].
        """
        q, v = self._q(q), self._v(v)
        a_macro = as_vector(a_macro, self.n_macro, "a_macro")
        return self.coupling_residual_unchecked(q, v, a_macro)

    def coupling_residual_unchecked(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray
    ) -> CouplingResidual:
        """:meth:`coupling_residual` without input checks."""
        return coupling_residual(
            self._model,
            self._data,
            self.n_macro,
            self.task_dim,
            self._ee,
            q,
            v,
            a_macro,
        )

    def coupling_residual_rows(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray, out=None
    ) -> np.ndarray:
        """:meth:`coupling_residual_unchecked`'s total at many states, (T, m) [m/s^2].

        The same numbers row by row (eqs. 5, 20), in fewer Python calls; the
        workspace is kept between calls of the same number of rows (a
        loop's every step).

        Args:
            q: joint positions, (T, nv) [rad].
            v: joint velocities, (T, nv) [rad/s].
            a_macro: macro joint accelerations, (T, n_macro) [rad/s^2].
            out: where the total goes, (T, m); a new array by default.
        """
        q = np.asarray(q, dtype=float)
        work = self._coupling_work
        if work is None or work.v_still.shape != q.shape:
            work = self._coupling_work = CouplingWorkspace(*q.shape, self.task_dim)
        total, _ = coupling_rows(
            self._model,
            self._data,
            self.n_macro,
            self.task_dim,
            self._ee,
            q,
            np.asarray(v, dtype=float),
            np.ascontiguousarray(a_macro, dtype=float),
            work=work,
            out=out,
        )
        return total

    def coupling_and_flange_rows(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The coupling's total and the flange position at many states.

        Row k of the result is :meth:`coupling_residual_unchecked`'s total
        [m/s^2] and :meth:`flange_position` [m] at row k of the inputs, bit
        for bit, in fewer Python calls: the analysis of a run's window.

        Args:
            q: joint positions, (T, nv) [rad].
            v: joint velocities, (T, nv) [rad/s].
            a_macro: macro joint accelerations, (T, n_macro) [rad/s^2].

        Returns:
            ``(coupling, flange)``, (T, m) and (T, 3).
        """
        return coupling_rows(
            self._model,
            self._data,
            self.n_macro,
            self.task_dim,
            self._ee,
            np.asarray(q, dtype=float),
            np.asarray(v, dtype=float),
            np.ascontiguousarray(a_macro, dtype=float),
            self._mini_ids[0],
        )

    # -- helpers --------------------------------------------------------------

    def _q(self, q) -> np.ndarray:
        return as_vector(q, self.nq, "q")

    def _v(self, v) -> np.ndarray:
        return as_vector(v, self.nv, "v")

    def __repr__(self) -> str:
        return (
            f"MacroMiniModel(macro={list(self.macro_joints)}, "
            f"mini={list(self.mini_joints)}, end_effector={self.end_effector!r}, "
            f"task={self.task!r})"
        )


def lock_joints(model: pin.Model, positions: Mapping[str, float]) -> pin.Model:
    """Reduced model with the named joints fixed at the given positions [rad].

    Raises:
        JointNotFound: a name is not a joint of ``model``.
    """
    names = list(model.names[1:])
    q_ref = pin.neutral(model)
    ids = []
    for name, value in positions.items():
        if name not in names:
            raise JointNotFound(name, names, "the model (locked_joints)")
        jid = model.getJointId(name)
        q_ref[model.idx_qs[jid]] = float(value)
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q_ref)
