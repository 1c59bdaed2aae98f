r"""The mini's controller: what runs on the mini's own computer.

:class:`Controller` is one object with a small surface: the hardware's
samples in (:class:`~mmnn.signals.Readings`), the mini's joint torques out.
It owns what a real cell's mini computer does at every tick:

1. the processing of the readings (:mod:`.processing`): hold what arrived,
   estimate the velocities the hardware does not send;
2. the task-space law (eq. 17, :class:`~.mini.MiniTaskSpaceLaw`) on the
   mini's own model, and its decoupler (the term NN), which carries its own
   estimates (the macro's acceleration and its delay predictor, filters,
   least squares).

It knows the mini's own model and nothing of the macro's inertia or of the
plant; the simulator, a study and a real-time loop all run this same
object. It steps N environments at once (its arrays have a leading
environment axis); with one environment :meth:`Controller.tick` takes and
returns unbatched arrays.

A tick in steady state is a fixed sequence of compiled calls on arrays
allocated once (by :meth:`Controller.readings` and the pieces' own
buffers); the Pinocchio evaluations go through the compiled helper of
:mod:`mmnn.model._native` when it is built.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidParameter
from ..interfaces import Decoupler
from ..signals import Measurement, Readings
from ..stacking import Stacked, stack_key, stack_pieces
from .decoupler import NoDecoupler
from .grouped import group_decouplers
from .mini import MiniTaskSpaceLaw
from .processing import ReadingProcessing


class Controller(Stacked):
    """The mini's controller: readings in, mini torques out.

    Args:
        processing: what it makes of the readings (:class:`ReadingProcessing`).
        law: the task-space law (eq. 17) on the mini's own model.
        decoupler: the term NN of eq. (17); none by default.

    Attributes:
        measurement: this tick's held and estimated signals (the law's and
            the decoupler's input).
        correction: this tick's NN, (N, m) [m/s^2].
        torque: this tick's mini torques, (N, n_mini) [N m].

    To build one for a scenario, use :meth:`from_scenario`.
    """

    parts = ("processing", "law", "decoupler")

    def stack_key(self) -> tuple:
        """What controllers must share to be stacked: processing and law.

        Their decouplers may differ: consecutive ones of one structure are
        stacked, and groups of different ones are stepped side by side
        (:class:`~.grouped.GroupedDecoupler`).
        """
        return (Controller, stack_key(self.processing), stack_key(self.law))

    @classmethod
    def stack(cls, pieces) -> Controller:
        """One controller for every environment of ``pieces``, in their order."""
        pieces = list(pieces)
        if len(pieces) == 1:
            return pieces[0]
        return cls(
            stack_pieces([p.processing for p in pieces]),
            stack_pieces([p.law for p in pieces]),
            group_decouplers([p.decoupler for p in pieces]),
        )

    def __init__(
        self,
        processing: ReadingProcessing,
        law: MiniTaskSpaceLaw,
        decoupler: Decoupler | None = None,
    ):
        self.processing = processing
        self.law = law
        self.decoupler = (
            decoupler if decoupler is not None else NoDecoupler(law.task_dim)
        )
        if self.decoupler.task_dim != law.task_dim:
            raise InvalidParameter(
                "decoupler task_dim",
                self.decoupler.task_dim,
                f"the task has {law.task_dim} axes",
            )
        self.n_env = law.n_env
        self._allocate()

    @classmethod
    def from_scenario(cls, scenario, **changes) -> Controller:
        """The controller of a scenario (a shipped name, a file or a ``Scenario``).

        Built by :func:`mmnn.experiments.controller_for`, which cuts the
        mini's knowledge out of the scenario's full model; the controller
        itself holds only the mini's own model.

        Args:
            scenario: the scenario.
            **changes: settings to change first, by dotted path (``__``
                for the dots: ``decoupler__type="dob"``).
        """
        from importlib import import_module  # the builder holds the full model

        return import_module("mmnn.experiments.deploy").controller_for(
            scenario, **changes
        )

    def keep(self, rows) -> None:
        """Keep the environments ``rows`` (in order), with what they hold.

        The measurement holds each path's last sample between deliveries:
        the kept rows keep theirs.
        """
        held = self.measurement.take(np.asarray(rows, dtype=np.int64))
        super().keep(rows)
        self.measurement = held

    def _allocate(self) -> None:
        self.measurement: Measurement = self.processing.measurement()
        self.correction = np.zeros((self.n_env, self.law.task_dim))
        self.torque = self.law.torque_out
        self._single = self.torque[0] if self.n_env == 1 else None

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.law.task_dim

    @property
    def reference(self):
        """The task reference the law tracks."""
        return self.law.reference

    @reference.setter
    def reference(self, reference) -> None:
        self.law.reference = reference

    @property
    def condition(self) -> np.ndarray:
        """The task Jacobian's condition number this tick, (N,)."""
        return self.law.condition

    @property
    def filtered_error(self) -> np.ndarray:
        """This tick's filtered error e_v (eqs. 13-14), (N, m) [m/s]."""
        return self.law.task.filtered_error

    @property
    def weights(self) -> np.ndarray | None:
        """What the decoupler learns, (N, n_features, m), or None."""
        return self.decoupler.weights

    def weight_groups(self) -> list[tuple[int, int, np.ndarray | None]]:
        """``(start, stop, weights)`` for consecutive environments learning alike.

        One entry for one kind of decoupler; one per group of a
        :class:`~.grouped.GroupedDecoupler`.
        """
        groups = getattr(self.decoupler, "weight_groups", None)
        if groups is not None:
            return groups()
        return [(0, self.n_env, self.decoupler.weights)]

    def readings(self) -> Readings:
        """Empty readings of this controller's layout, to fill and :meth:`tick` with."""
        return self.processing.readings()

    def report(self, e: int = 0) -> dict:
        """What the controller records of environment ``e`` for its results.

        ``{"supervisor": ...}`` when its decoupler supervises itself (the
        default decoupler; ``metrics.json["supervisor"]``), else ``{}``.
        """
        report = getattr(self.decoupler, "report", None)
        record = None if report is None else report(e)
        return {} if record is None else {"supervisor": record}

    def reset(self) -> None:
        """Forget every estimate, filter and learned weight."""
        self.processing.reset()
        self.law.reset()
        self.decoupler.reset()
        self.correction[:] = 0.0

    def tick(self, t: float, readings: Readings, strict: bool = True) -> np.ndarray:
        """One control tick: the mini's joint torques for the readings delivered.

        Args:
            t: the controller's clock [s].
            readings: what arrived since the last tick (every channel's
                ``fresh`` is cleared here: it has been read).
            strict: raise when a task Jacobian is singular (the torque is
                then NaN); the simulator reads :meth:`singular` instead.

        Returns:
            The mini torques, (n_mini,) [N m] with one environment, else
            (N, n_mini); the controller's own buffer, refreshed every tick.

        Raises:
            SingularJacobian: ``strict`` and a task Jacobian is singular.
            ShapeMismatch: the decoupler's output is not (N, m).
        """
        measurement = self.measurement
        self.processing.process(t, readings, measurement)
        task = self.law.task_errors(measurement)
        correction = self.decoupler.compute_correction(measurement, task)
        self.law.torque(correction, measurement)
        if correction is not self.correction:
            self.correction[:] = correction
        if strict and self.law.n_singular:
            raise self.singular_error(int(np.argmax(self.law.singular())))
        return self._single if self._single is not None else self.torque

    def singular(self) -> np.ndarray:
        """Environments whose task Jacobian was singular this tick, (N,) bool."""
        return self.law.singular()

    @property
    def n_singular(self) -> int:
        """How many environments' task Jacobians were singular this tick."""
        return self.law.n_singular

    def singular_error(self, e: int):
        """The :class:`~mmnn.errors.SingularJacobian` of environment ``e`` this tick."""
        return self.law.singular_error(e, self.measurement)
