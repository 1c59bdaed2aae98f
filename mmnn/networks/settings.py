"""Settings of the two network decouplers, and the functions that build them.

:class:`RBFSettings` (the paper's network, ``[decoupler.rbf]``) and
:class:`PredictionErrorSettings` (mmnn's default, ``[decoupler.prediction_error]``)
share the keys of the RBF layer (:class:`RBFLayerSettings`); the inputs
and their ranges are common to every decoupler and come with the
:class:`~mmnn.networks.NetworkInputs` the builders are given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import non_negative, positive
from .._validation import seed as valid_seed
from ..errors import InvalidParameter
from .adaptation import SigmaModificationLaw
from .centers import (
    grid_centers,
    grid_width,
    halton_centers,
    nearest_neighbour_width,
    trajectory_centers,
)
from .decoupler import AdaptiveDecoupler
from .inputs import NetworkInputs
from .prediction_error import ModulatedRegressor, PredictionErrorDecoupler
from .rbf import RBFNetwork

CENTER_PLACEMENTS = ("auto", "grid", "halton", "trajectory")

#: How a modulator is carried over its lag.
PREDICTIONS = ("none", "ahead")

#: ``centers = "auto"`` uses a grid up to this many units, else Halton.
AUTO_GRID_MAX_UNITS = 81


@dataclass(frozen=True)
class RBFLayerSettings:
    """Where the Gaussian units of an RBF layer sit (eqs. 18-19).

    Attributes:
        centers: ``"auto"`` (a 3-per-input grid while that stays within 81
            units, else Halton), ``"grid"``, ``"halton"`` or ``"trajectory"``.
        grid: points per input for the grid (default 3 each).
        n_units: number of units for halton and trajectory placement.
        width: Gaussian width in normalised units; by default the grid
            spacing, or the mean nearest-neighbour distance of the centres.
        bias: add a constant unit.
        trajectory: for ``centers = "trajectory"``: a ``timeseries.npz``
            from an earlier run whose measured inputs are clustered.
        trajectory_seed: seed of that clustering.
    """

    centers: str = "auto"
    grid: tuple[int, ...] = ()
    n_units: int = 25
    width: float | None = None
    bias: bool = False
    trajectory: str | None = None
    trajectory_seed: int = 0

    def __post_init__(self):
        if self.width is not None:
            positive(self.width, "width")
        if self.n_units < 1:
            raise InvalidParameter("n_units", self.n_units, "must be >= 1")
        if any(count < 1 for count in self.grid):
            raise InvalidParameter("grid", list(self.grid), "every count must be >= 1")
        valid_seed(self.trajectory_seed, "trajectory_seed")


@dataclass(frozen=True)
class RBFSettings(RBFLayerSettings):
    """``[decoupler.rbf]``: the paper's adaptive network (eqs. 17-19, 29-30).

    Attributes:
        adaptation_gain: Gamma [1/s^2 per unit activation^2]. Default 1e4:
            about 120 times below the admissible limit of the update-then-use
            loop on the paper's arm (1.19e6), and enough for the paper's
            targets (``docs/results.md``).
        sigma: leakage of eqs. (29)-(30) [s/m]. Default 0.1: bounds the
            weights (eq. 40 is finite) without measurable loss; at 10 the
            leakage undoes the learning.
        integration: ``"exact"`` (zero-order-hold exact, cannot blow up;
            default) or ``"euler"`` (explicit Euler).
        order: ``"update_then_use"`` (default: no one-step delay in the
            adaptation loop) or ``"use_then_update"``.
    """

    adaptation_gain: float = 1.0e4
    sigma: float = 0.1
    integration: str = "exact"
    order: str = "update_then_use"

    def __post_init__(self):
        super().__post_init__()
        positive(self.adaptation_gain, "adaptation_gain")
        non_negative(self.sigma, "sigma")


@dataclass(frozen=True)
class PredictionErrorSettings(RBFLayerSettings):
    """``[decoupler.prediction_error]``: mmnn's default decoupler.

    See :mod:`.prediction_error`.

    Attributes:
        regressor: ``"model"`` (the coupling as the mini's own model shapes
            it, term by term: :mod:`.model_regressor`; needs no declared
            input range) or ``"rbf"`` (RBF units on declared inputs, times
            the modulators).
        supervisor: with the model regressor, apply the learned
            correction, the model's prediction alone or none, whichever the
            readings say leaves the least (:mod:`.supervisor`); False: always
            the learned one.
        lead: with the model regressor, also the acceleration rate's terms
            (a learned correction of the prediction's timing).
        modulators: signals multiplying the RBF units (``"rbf"``); default
            the macro's joint accelerations. Scaled by their declared range or span if
            one is given, else used in their own units.
        filter_cutoff: cut-off of the prediction-error filter F [Hz].
        memory: forgetting time of the least squares [s].
        initial_covariance: initial covariance p0 of the least squares;
            by default 1000 with the model regressor (on data normalised to
            unit size: one value for every arm) and 10 with ``"rbf"``.
        prior: ``"mini_model"``: start from the coupling the mini's own
            model predicts from the macro's motion and learn what it misses
            (with the model regressor its weights start at that prediction;
            with ``"rbf"`` it is added, :mod:`mmnn.estimators.feedforward`);
            ``"none"``: learn it all.
        prior_prediction: how the prior carries the macro's acceleration
            over its lag (``"ahead"`` or ``"none"``, as the feedforward's
            ``prediction``).
        prior_window: velocity samples in the prior's fit; by default the
            modulators' ``window``.
        prior_order: polynomial order of that fit; by default ``order``.
        friction_velocity: v_0 of the friction features [rad/s] (see
            :class:`~mmnn.networks.PredictionErrorDecoupler`); 0 for none.
        command_features: also learn what the mini's own inertia error makes
            of its commanded task acceleration (see
            :mod:`.prediction_error`, 4.).
        prediction: ``"ahead"`` carries each modulator that is a joint
            acceleration or an IMU channel over its known lag (the readings'
            age and filters, the held command) by a polynomial fit of its
            last ``window`` readings; ``"none"`` uses it as it arrives.
        window: readings in that fit.
        order: its polynomial order.
        safe_window: readings in the smoother fit of the macro's acceleration
            that the supervisor switches to, learning anew, the first time
            the correction drives the macro (a loop through a light macro
            joint; :mod:`mmnn.networks.supervisor`); 0 for no such switch.

    The defaults are those of a scenario without a
    ``[decoupler.prediction_error]`` table; the shipped paper scenarios
    carry the league's tuned tables (``examples/tune_league.py``, chosen on
    noise seed 1, reported on seed 2; ``docs/results.md``).
    """

    regressor: str = "model"
    supervisor: bool = True
    lead: bool = True
    lead_cutoff: float = 50.0
    lead_window: int | None = None
    modulators: tuple[str, ...] = ("a[macro]",)
    filter_cutoff: float = 1.0
    memory: float = 10.0
    initial_covariance: float | None = None
    prior: str = "mini_model"
    prior_prediction: str = "ahead"
    prior_window: int | None = None
    prior_order: int | None = None
    friction_velocity: float = 0.01
    command_features: bool = True
    prediction: str = "ahead"
    window: int = 16
    order: int = 3
    safe_window: int = 24

    def __post_init__(self):
        super().__post_init__()
        if self.safe_window != 0 and not (
            int(self.safe_window) == self.safe_window and self.order < self.safe_window
        ):
            raise InvalidParameter(
                "safe_window",
                self.safe_window,
                f"must be 0 (no safe setting) or a whole number > order ({self.order})",
            )

    @property
    def initial_covariance_in_force(self) -> float:
        """The initial covariance in force: the set one, or the regressor's default."""
        if self.initial_covariance is not None:
            return self.initial_covariance
        if self.regressor == "model":
            return MODEL_INITIAL_COVARIANCE
        return RBF_INITIAL_COVARIANCE


#: The default p0 of each regressor (``initial_covariance = None``).
RBF_INITIAL_COVARIANCE = 10.0
MODEL_INITIAL_COVARIANCE = 1000.0


def build_network(
    layer: RBFLayerSettings,
    inputs: NetworkInputs,
    n_outputs: int,
    trajectory_inputs: np.ndarray | None = None,
) -> RBFNetwork:
    """The RBF layer described by ``layer`` over ``inputs``.

    Args:
        layer: where the units sit.
        inputs: the inputs and their normalisation.
        n_outputs: number of outputs m (task axes).
        trajectory_inputs: raw inputs visited by a recorded run, (T, d), for
            ``centers = "trajectory"``.

    Raises:
        InvalidParameter: inconsistent settings (wrong grid size, unknown
            placement, trajectory placement without a recording).
    """
    d = inputs.size
    placement = layer.centers
    if placement == "auto":
        counts = layer.grid or (3,) * d
        placement = "grid" if int(np.prod(counts)) <= AUTO_GRID_MAX_UNITS else "halton"
    if placement == "grid":
        counts = layer.grid or (3,) * d
        if len(counts) != d:
            raise InvalidParameter(
                "grid", list(counts), f"needs one count per input ({d}: {inputs.names})"
            )
        centers = grid_centers(counts)
        width = grid_width(counts) if layer.width is None else layer.width
    elif placement == "halton":
        centers = halton_centers(layer.n_units, d)
        width = nearest_neighbour_width(centers) if layer.width is None else layer.width
    elif placement == "trajectory":
        if trajectory_inputs is None:
            raise InvalidParameter(
                "centers", "trajectory", "needs recorded inputs (set 'trajectory')"
            )
        samples = inputs.normalize(np.asarray(trajectory_inputs, dtype=float))
        centers = trajectory_centers(samples, layer.n_units, layer.trajectory_seed)
        width = nearest_neighbour_width(centers) if layer.width is None else layer.width
    else:
        raise InvalidParameter(
            "centers",
            layer.centers,
            f"must be one of {', '.join(CENTER_PLACEMENTS)}",
        )
    return RBFNetwork(centers, width, n_outputs, bias=layer.bias)


def build_rbf_decoupler(
    settings: RBFSettings,
    inputs: NetworkInputs,
    n_outputs: int,
    dt: float,
    trajectory_inputs: np.ndarray | None = None,
) -> AdaptiveDecoupler:
    """The paper's adaptive decoupler (eqs. 17-19, 29-30) from ``settings``.

    Args:
        settings: network and law settings.
        inputs: the network's inputs.
        n_outputs: number of task axes m.
        dt: control period [s].
        trajectory_inputs: as :func:`build_network`.
    """
    network = build_network(settings, inputs, n_outputs, trajectory_inputs)
    law = SigmaModificationLaw(
        settings.adaptation_gain, settings.sigma, dt, n_outputs, settings.integration
    )
    return AdaptiveDecoupler(network, law, inputs, settings.order)


def build_prediction_error_decoupler(
    settings: PredictionErrorSettings,
    inputs: NetworkInputs,
    modulators: NetworkInputs,
    gains: tuple,
    dt: float,
    trajectory_inputs: np.ndarray | None = None,
    predicted=None,
    prior=None,
    n_mini: int = 0,
) -> PredictionErrorDecoupler:
    """The default decoupler (prediction error, RLS) from the mini's own gains.

    Args:
        settings: decoupler settings.
        inputs: inputs of the RBF units.
        modulators: the signals multiplying the units (``settings.modulators``
            selected with their ranges).
        gains: the mini's ``(kp, kd, lam)`` per axis [1/s^2, 1/s, 1/s].
        dt: control period [s].
        trajectory_inputs: as :func:`build_network`.
        predicted: the modulators' predictions (``prediction = "ahead"``).
        prior: the model-based correction to add (for ``prior =
            "mini_model"``), or None.
        n_mini: number of mini joints (for the friction features).
    """
    kp, kd, lam = gains
    m = np.size(kp)
    network = build_network(settings, inputs, m, trajectory_inputs)
    if settings.prediction not in PREDICTIONS:
        raise InvalidParameter(
            "prediction",
            settings.prediction,
            f"must be one of {', '.join(PREDICTIONS)}",
        )
    if settings.prediction == "none":
        predicted = None
    return PredictionErrorDecoupler(
        ModulatedRegressor(network, inputs, modulators, predicted),
        kp,
        kd,
        lam,
        dt,
        filter_cutoff=settings.filter_cutoff,
        memory=settings.memory,
        initial_covariance=settings.initial_covariance_in_force,
        prior=prior,
        friction_velocity=settings.friction_velocity or None,
        n_mini=n_mini,
        command_features=settings.command_features,
    )
