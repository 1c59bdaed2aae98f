r"""The mini controller's knowledge: its own model, placed on the flange.

The mini knows itself as a fixed-base arm, and where its base is: the flange
pose, from the macro's joint readings and the macro's *kinematics* (what the
macro's real-time interface reports as its tool pose). It knows no macro
inertia. With the macro held still, this gives every term of eq. (3) and of
the mini controller (eq. 7):

- the mini's inertia block :math:`[m_{22}\ m_{23};\ m_{32}\ m_{33}]`,
- :math:`\tilde C` — the mini's nonlinear effects with the macro still,
  including gravity as seen in the flange frame,
- the world-frame task Jacobian of the mini joints at the measured macro
  configuration, and :math:`\dot J\dot\theta` with zero macro velocity.
"""

from __future__ import annotations

import hashlib
import pickle
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..errors import InvalidParameter
from ..stacking import Stacked
from . import _native
from ._coupling import (
    CouplingResidual,
    CouplingWorkspace,
    coupling_residual,
    coupling_rows,
    sensitivity_rows,
)


class MiniTerms(NamedTuple):
    r"""The terms of eq. (7) at one instant, all in world axes.

    Attributes:
        mass_matrix: mini inertia block, (n_mini, n_mini) [kg m^2].
        nonlinear_effects: :math:`\tilde C`, (n_mini,) [N m].
        jacobian: task Jacobian of the mini joints, (m, n_mini) [m/rad].
        jacobian_dot_times_v: :math:`\dot J \dot\theta` with the macro
            still, (m,) [m/s^2].
    """

    mass_matrix: np.ndarray
    nonlinear_effects: np.ndarray
    jacobian: np.ndarray
    jacobian_dot_times_v: np.ndarray


class MiniModel:
    """Everything the mini controller is allowed to compute.

    Built by :meth:`mmnn.MacroMiniModel.mini_knowledge`. It holds one
    Pinocchio model: the mini's links with their inertias, mounted on the
    macro's kinematic chain with every macro inertia set to zero. Evaluated
    at the measured macro angles with zero macro velocity, that is the mini
    as a fixed-base arm placed at the measured flange pose.

    Attributes:
        nv: number of mini joints.
        n_macro: number of macro joints (for the encoder readings).
        task_dim: task dimension m.
        joint_names: mini joint names, in order.
    """

    def __init__(
        self, mounted: pin.Model, n_macro: int, end_effector: str, task_dim: int
    ):
        self._model = mounted
        self._data = mounted.createData()
        # the coupling's own workspace: its Pinocchio passes must not overwrite
        # the inertia and nonlinear effects that evaluate() hands out as views
        self._coupling_data = mounted.createData()
        self._ee = mounted.getFrameId(end_effector)
        self.n_macro = int(n_macro)
        self.nv = mounted.nv - self.n_macro
        self.task_dim = int(task_dim)
        self.joint_names = tuple(mounted.names[1 + self.n_macro :])
        self._q = np.zeros(mounted.nq)
        self._v = np.zeros(mounted.nv)  # macro part stays zero: macro held still
        # Pinocchio versions differ in whether computeAllTerms fills the lower
        # triangle of M; find out once
        probe = mounted.createData()
        pin.computeAllTerms(mounted, probe, pin.neutral(mounted) + 0.1, self._v)
        self._full_mass = bool(np.allclose(probe.M, probe.M.T, rtol=0, atol=1e-14))
        # views into Pinocchio's data, refreshed in place by computeAllTerms
        self._mass = self._data.M[self.n_macro :, self.n_macro :]
        self._nle = self._data.nle[self.n_macro :]

    # -- fast path -----------------------------------------------------------

    def evaluate(
        self, q_macro: np.ndarray, q_mini: np.ndarray, v_mini: np.ndarray
    ) -> MiniTerms:
        """All terms of eq. (7) for one control step, without input checks.

        Args:
            q_macro: macro joint readings, (n_macro,) [rad].
            q_mini: mini joint positions, (n_mini,) [rad].
            v_mini: mini joint velocities, (n_mini,) [rad/s].

        Returns:
            The :class:`MiniTerms` at this instant, in world axes. The mass
            matrix and nonlinear effects are views into this model's
            workspace, overwritten by the next call; copy them to keep them.
        """
        q = self._q
        q[: self.n_macro] = q_macro
        q[self.n_macro :] = q_mini
        return self.evaluate_readings(q, v_mini)

    def evaluate_readings(self, q: np.ndarray, v_mini: np.ndarray) -> MiniTerms:
        """:meth:`evaluate` from the joint readings in one vector.

        Args:
            q: macro then mini joint readings, (n_macro + n_mini,) [rad]
                (a measurement's ``q``).
            v_mini: mini joint velocities, (n_mini,) [rad/s].
        """
        model, data, ee, nm, m = (
            self._model,
            self._data,
            self._ee,
            self.n_macro,
            self.task_dim,
        )
        v = self._v
        v[nm:] = v_mini
        # one pass: M (CRBA), nle (RNEA with zero acceleration, which leaves the
        # bias accelerations in data.a), joint Jacobians and placements
        pin.computeAllTerms(model, data, q, v)
        mass = self._mass
        if not self._full_mass:
            mass = np.triu(mass) + np.triu(mass, 1).T
        acc = pin.getFrameClassicalAcceleration(
            model, data, ee, pin.LOCAL_WORLD_ALIGNED
        ).linear[:m]
        jac = pin.getFrameJacobian(model, data, ee, pin.LOCAL_WORLD_ALIGNED)
        return MiniTerms(mass, self._nle, jac[:m, nm:], acc)

    # -- checked, one quantity each ----------------------------------------

    def mass_matrix(self, q_mini) -> np.ndarray:
        """Mini inertia block (eq. 3), (n_mini, n_mini) [kg m^2].

        It does not depend on the macro's configuration.
        """
        q_mini = as_vector(q_mini, self.nv, "q_mini")
        return self.evaluate(
            np.zeros(self.n_macro), q_mini, np.zeros(self.nv)
        ).mass_matrix

    def nonlinear_effects(self, q_macro, q_mini, v_mini) -> np.ndarray:
        r""":math:`\tilde C` of eq. (3): macro still, gravity in flange axes [N m]."""
        return self._checked(q_macro, q_mini, v_mini).nonlinear_effects

    def task_jacobian(self, q_macro, q_mini) -> np.ndarray:
        """World-frame task Jacobian of the mini joints, (m, n_mini) [m/rad]."""
        return self._checked(q_macro, q_mini, np.zeros(self.nv)).jacobian

    def task_jacobian_dot_times_v(self, q_macro, q_mini, v_mini) -> np.ndarray:
        r""":math:`\dot J\dot\theta` with zero macro velocity, (m,) [m/s^2]."""
        return self._checked(q_macro, q_mini, v_mini).jacobian_dot_times_v

    def task_position(self, q_macro, q_mini) -> np.ndarray:
        """End-point position from the mini's kinematics, (m,) [m]."""
        q_macro = as_vector(q_macro, self.n_macro, "q_macro")
        q_mini = as_vector(q_mini, self.nv, "q_mini")
        q = np.concatenate([q_macro, q_mini])
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._ee].translation[: self.task_dim].copy()

    # -- what the mini can compute from every joint reading -----------------

    def end_point_state(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """End-point position [m] and velocity [m/s] from the joint readings.

        The kinematics of the macro chain and the mini, evaluated at the
        readings of every joint (macro first): what the mini can know of
        its end-point without the external sensor, exact for a rigid arm
        whose kinematics are right.

        Args:
            q: joint position readings, macro then mini, (nq,) [rad].
            v: joint velocity readings, (nv,) [rad/s].
        """
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q, v)
        placement = pin.updateFramePlacement(model, data, self._ee)
        velocity = pin.getFrameVelocity(model, data, self._ee, pin.LOCAL_WORLD_ALIGNED)
        m = self.task_dim
        return placement.translation[:m].copy(), velocity.linear[:m].copy()

    def coupling_residual(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray
    ) -> CouplingResidual:
        r"""The coupling :math:`r` as the mini's own model predicts it.

        The same expression as :meth:`mmnn.MacroMiniModel.coupling_residual`
        on the mini's own model: its inertias, the macro's kinematics. Only
        bodies the mini carries enter :math:`M_{21}` and :math:`\Delta C`, so
        for a rigid arm with a right mini model this is the true coupling;
        with model error or an unknown payload it is the nominal one.

        Args:
            q: joint readings, macro then mini, (nq,) [rad].
            v: joint velocity readings, (nv,) [rad/s].
            a_macro: macro joint accelerations, (n_macro,) [rad/s^2].
        """
        return coupling_residual(
            self._model,
            self._coupling_data,
            self.n_macro,
            self.task_dim,
            self._ee,
            q,
            v,
            a_macro,
        )

    def coupling_residual_rows(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a_macro: np.ndarray,
        work: CouplingWorkspace | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        r""":meth:`coupling_residual`'s total at many readings, (T, m) [m/s^2].

        The same numbers row by row (:func:`~._coupling.coupling_rows`), in
        one call: the batched loop's form of the decoupler's prior.

        Args:
            q: joint readings, (T, nq) [rad].
            v: joint velocity readings, (T, nv) [rad/s].
            a_macro: macro joint accelerations, (T, n_macro) [rad/s^2].
            work: arrays to work in (:class:`~._coupling.CouplingWorkspace`).
            out: where the result goes, (T, m).
        """
        total, _ = coupling_rows(
            self._model,
            self._coupling_data,
            self.n_macro,
            self.task_dim,
            self._ee,
            q,
            v,
            a_macro,
            work=work,
            out=out,
        )
        return total

    def coupling_sensitivity_rows(
        self,
        q: np.ndarray,
        v: np.ndarray,
        work: CouplingWorkspace,
        sensitivity: np.ndarray,
        bias: np.ndarray,
        carried: np.ndarray,
    ) -> None:
        r"""The predicted coupling as :math:`r = A\,\ddot\theta_1 + b` at many readings.

        :math:`A` (T, m, n_macro) [m/rad] is what each macro joint's
        acceleration adds, :math:`b` (T, m) [m/s^2] what the velocities
        make (eqs. 5, 20; :func:`~._coupling.sensitivity_rows`), on the
        mini's own model.

        Args:
            q: joint readings, (T, nq) [rad].
            v: joint velocity readings, (T, nv) [rad/s].
            work: arrays to work in (:class:`~._coupling.CouplingWorkspace`).
            sensitivity: A, written.
            bias: b, written.
            carried: the end-point velocity the macro's joints give it,
                :math:`J_1\dot\theta_1` (T, m) [m/s], written.
        """
        sensitivity_rows(
            self._model,
            self._coupling_data,
            self.n_macro,
            self._ee,
            q,
            v,
            work,
            sensitivity,
            bias,
            carried,
        )

    @property
    def pinocchio_model(self):
        """The mini's own Pinocchio model (the macro's joints massless)."""
        return self._model

    def weight_torque(self, gravity: float = 9.81) -> float:
        r"""The mini's weight torque :math:`\tau_s` [N m]: its scale of torques.

        :math:`\sum_b m_b\,g\,\lVert c_b - o\rVert` over the mini's bodies,
        with :math:`c_b` their centres of mass and o the first mini joint,
        every joint at zero: the torque its weight would need at its base,
        whatever the direction of gravity.

        Args:
            gravity: the acceleration g [m/s^2].
        """
        model = self._model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        first = self.n_macro + 1  # the universe is joint 0
        origin = data.oMi[first].translation
        total = 0.0
        for joint in range(first, model.njoints):
            inertia = model.inertias[joint]
            centre = data.oMi[joint].act(inertia.lever)
            total += inertia.mass * gravity * float(np.linalg.norm(centre - origin))
        return total

    def digest(self) -> str:
        """SHA-256 of the serialised Pinocchio model: equal knowledge, equal digests."""
        return hashlib.sha256(pickle.dumps(self._model)).hexdigest()

    def _checked(self, q_macro, q_mini, v_mini) -> MiniTerms:
        terms = self.evaluate(
            as_vector(q_macro, self.n_macro, "q_macro"),
            as_vector(q_mini, self.nv, "q_mini"),
            as_vector(v_mini, self.nv, "v_mini"),
        )
        return MiniTerms(*(np.array(term) for term in terms))


class MiniModels(Stacked):
    """The mini's own models of N environments, evaluated together.

    Each environment keeps its own model (its own knowledge, e.g. an
    inertial error of its own); the compiled helper of
    :mod:`mmnn.model._native`, when it is built, evaluates every row in one
    call, else each row is one call of its model; the same numbers either
    way.

    Args:
        minis: one mini model per environment (often the same object), all
            of one arm layout (macro joints, mini joints, task dimension).
    """

    shared = ("n_macro", "nv", "task_dim")
    env_fields = ("minis",)

    def __init__(self, minis):
        self.minis = list(minis)
        first = self.minis[0]
        self.n_macro, self.nv, self.task_dim = first.n_macro, first.nv, first.task_dim
        layout = (self.n_macro, self.nv, self.task_dim)
        for mini in self.minis:
            if (mini.n_macro, mini.nv, mini.task_dim) != layout:
                raise InvalidParameter(
                    "minis",
                    (mini.n_macro, mini.nv, mini.task_dim),
                    f"every mini model must have the layout {layout} "
                    "(macro joints, mini joints, task dimension)",
                )
        self.n_env = len(self.minis)
        self._allocate()

    def _allocate(self) -> None:
        minis = self.minis
        self._models = [mini._model for mini in minis]
        self._datas = [mini._data for mini in minis]
        self._frames = [int(mini._ee) for mini in minis]
        self._full = [mini._full_mass for mini in minis]
        groups: dict[int, list[int]] = {}
        for e, mini in enumerate(minis):
            groups.setdefault(id(mini), []).append(e)
        # environments sharing one model: one call of the coupling for them
        nv = self.n_macro + self.nv
        self._groups = [
            (
                minis[rows[0]],
                np.array(rows),
                len(rows) == len(minis),
                CouplingWorkspace(len(rows), nv, self.task_dim),
            )
            for rows in groups.values()
        ]

    def terms(self) -> MiniTerms:
        """Empty :class:`MiniTerms` of (N, ...) arrays for :meth:`evaluate_readings`."""
        n, nv, m = self.n_env, self.nv, self.task_dim
        return MiniTerms(
            np.empty((n, nv, nv)),
            np.empty((n, nv)),
            np.empty((n, m, nv)),
            np.empty((n, m)),
        )

    def evaluate_readings(self, q: np.ndarray, v: np.ndarray, out: MiniTerms) -> None:
        """Every environment's eq. (7) terms from its joint readings, into ``out``.

        Args:
            q: macro then mini joint readings, (N, n_macro + n_mini) [rad],
                C-contiguous.
            v: joint velocity readings, macro then mini, (N, nv) [rad/s],
                C-contiguous (the macro's are not used: the mini's model is
                evaluated with the macro still).
            out: (N, ...) arrays (:meth:`terms`): the mini's inertia
                [kg m^2], nonlinear effects [N m], task Jacobian [m/rad] and
                J-dot v with the macro still [m/s^2].
        """
        mass, nle, jac, jdv = out
        rows = _native.ROWS
        if rows is not None:
            rows.mini_terms(
                self._models,
                self._datas,
                self._frames,
                self.n_macro,
                self.task_dim,
                self._full,
                q,
                v,
                mass,
                nle,
                jac,
                jdv,
            )
            return
        v_mini = v[:, self.n_macro :]
        for e, mini in enumerate(self.minis):
            mass[e], nle[e], jac[e], jdv[e] = mini.evaluate_readings(q[e], v_mini[e])

    def coupling_residual(
        self, q: np.ndarray, v: np.ndarray, a_macro: np.ndarray, out: np.ndarray
    ) -> None:
        r"""Every environment's :meth:`MiniModel.coupling_residual` total, into ``out``.

        Args:
            q: joint readings, (N, nq) [rad].
            v: joint velocity readings, (N, nv) [rad/s].
            a_macro: macro joint accelerations, (N, n_macro) [rad/s^2].
            out: (N, m) [m/s^2].
        """
        for mini, rows, whole, work in self._groups:
            if whole:
                mini.coupling_residual_rows(q, v, a_macro, work, out)
            else:
                out[rows] = mini.coupling_residual_rows(
                    q[rows], v[rows], a_macro[rows], work
                )

    def coupling_sensitivity(
        self,
        q: np.ndarray,
        v: np.ndarray,
        sensitivity: np.ndarray,
        bias: np.ndarray,
        carried: np.ndarray,
    ) -> None:
        r"""Every environment's :meth:`MiniModel.coupling_sensitivity_rows`.

        Args:
            q: joint readings, (N, nq) [rad].
            v: joint velocity readings, (N, nv) [rad/s].
            sensitivity: :math:`A`, (N, m, n_macro) [m/rad], written.
            bias: :math:`b`, (N, m) [m/s^2], written.
            carried: :math:`J_1\dot\theta_1`, (N, m) [m/s], written.
        """
        for mini, rows, whole, work in self._groups:
            if whole:
                mini.coupling_sensitivity_rows(q, v, work, sensitivity, bias, carried)
            else:
                parts = (
                    np.empty((rows.size, *sensitivity.shape[1:])),
                    np.empty((rows.size, bias.shape[1])),
                    np.empty((rows.size, carried.shape[1])),
                )
                mini.coupling_sensitivity_rows(q[rows], v[rows], work, *parts)
                sensitivity[rows], bias[rows], carried[rows] = parts

    def end_point_states(
        self, q: np.ndarray, v: np.ndarray, x: np.ndarray, xd: np.ndarray
    ) -> None:
        """Every environment's :meth:`MiniModel.end_point_state`, into ``x``, ``xd``."""
        for e, mini in enumerate(self.minis):
            x[e], xd[e] = mini.end_point_state(q[e], v[e])
