"""The adaptive RBF decoupler's settings, and the factory that builds it.

:class:`RBFSettings` holds the package's default network settings; every
scenario starts from these and overrides what it declares.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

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
from .inputs import NetworkInputs, available_inputs
from .prediction_error import ModulatedRegressor, PredictionErrorDecoupler
from .rbf import RBFNetwork

CENTER_PLACEMENTS = ("auto", "grid", "halton", "trajectory")

#: ``centers = "auto"`` uses a grid up to this many units, else Halton.
AUTO_GRID_MAX_UNITS = 81


@dataclass(frozen=True)
class RBFSettings:
    """Settings of the adaptive RBF decoupler (eqs. 17-19, 29-30).

    Attributes:
        inputs: selected inputs; names from
            :func:`~mmnn.networks.available_inputs`, or groups ``q[macro]``,
            ``v[macro]``, ``q[mini]``, ``v[mini]``, ``x`` (all task axes),
            ``x_r`` (all reference axes). Default: the macro's joint angles
            and velocities, the coupling's main drivers.
        ranges: declared range ``[low, high]`` per input (or per group),
            mapped to [-1, 1] by the normalisation.
        spans: half-widths around each input's initial value, an alternative
            to ``ranges`` (e.g. ``{"q[macro]" = 0.05}`` for every macro joint
            around its start angle). Every input needs a range or a span.
        centers: ``"auto"`` (a 3-per-input grid while that stays within 81
            units, else Halton), ``"grid"``, ``"halton"`` or ``"trajectory"``.
        grid: points per input for the grid (default 3 each).
        n_units: number of units for halton and trajectory placement.
        width: Gaussian width in normalised units; by default the grid
            spacing, or the mean nearest-neighbour distance of the centres.
        bias: add a constant unit.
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
        trajectory: for ``centers = "trajectory"``: a ``timeseries.npz``
            from an earlier run whose measured inputs are clustered.
        trajectory_seed: seed of that clustering.
    """

    inputs: tuple[str, ...] = ("q[macro]", "v[macro]")
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    spans: dict[str, float] = field(default_factory=dict)
    centers: str = "auto"
    grid: tuple[int, ...] = ()
    n_units: int = 25
    width: float | None = None
    bias: bool = False
    adaptation_gain: float = 1.0e4
    sigma: float = 0.1
    integration: str = "exact"
    order: str = "update_then_use"
    trajectory: str | None = None
    trajectory_seed: int = 0


def expand_inputs(
    names: Sequence[str],
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
) -> list[str]:
    """Expand group names (``q[macro]``, ``x``, ...) into single inputs."""
    axes = ("x", "y", "z")[:task_dim]
    groups = {
        "q[macro]": [f"q[{j}]" for j in macro_joints],
        "v[macro]": [f"v[{j}]" for j in macro_joints],
        "q[mini]": [f"q[{j}]" for j in mini_joints],
        "v[mini]": [f"v[{j}]" for j in mini_joints],
        "a[macro]": [f"a[{j}]" for j in macro_joints],
        "a[mini]": [f"a[{j}]" for j in mini_joints],
        "x": list(axes),
        "x_r": [f"{a}_r" for a in axes],
    }
    out: list[str] = []
    for name in names:
        for single in groups.get(name, [name]):
            if single not in out:
                out.append(single)
    return out


def expand_ranges(
    ranges: Mapping[str, Sequence[float]],
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
) -> dict[str, tuple[float, float]]:
    """Ranges per single input; a group's range applies to each member.

    An entry for a single input overrides its group's entry.
    """
    groups: dict[str, tuple[float, float]] = {}
    singles: dict[str, tuple[float, float]] = {}
    for name, bounds in ranges.items():
        if len(bounds) != 2:
            raise InvalidParameter(
                f"range of {name}", list(bounds), "needs [low, high]"
            )
        members = expand_inputs([name], macro_joints, mini_joints, task_dim)
        target = singles if members == [name] else groups
        for member in members:
            target[member] = (float(bounds[0]), float(bounds[1]))
    return {**groups, **singles}


def resolve_ranges(
    settings: RBFSettings,
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
    initial_inputs: Mapping[str, float] | None = None,
) -> dict[str, tuple[float, float]]:
    """Ranges per single input from ``ranges`` and ``spans``.

    A span gives ``(initial - span, initial + span)`` with the input's value
    at the start of the run; explicit ranges win over spans.
    """
    out: dict[str, tuple[float, float]] = {}
    for name, half in settings.spans.items():
        for single in expand_inputs([name], macro_joints, mini_joints, task_dim):
            if initial_inputs is None or single not in initial_inputs:
                raise InvalidParameter(
                    f"span of {single}", half, "needs the input's initial value"
                )
            if not half > 0:
                raise InvalidParameter(f"span of {single}", half, "must be > 0")
            mid = float(initial_inputs[single])
            out[single] = (mid - float(half), mid + float(half))
    out.update(expand_ranges(settings.ranges, macro_joints, mini_joints, task_dim))
    return out


def build_network(
    settings: RBFSettings,
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
    dt: float,
    trajectory_inputs: np.ndarray | None = None,
    initial_inputs: Mapping[str, float] | None = None,
) -> tuple[RBFNetwork, NetworkInputs]:
    """The RBF layer and its inputs described by ``settings``.

    Args:
        settings: network settings.
        macro_joints: macro joint names.
        mini_joints: mini joint names.
        task_dim: task dimension m.
        dt: control period [s].
        trajectory_inputs: raw inputs visited by a recorded run, (T, d), for
            ``centers = "trajectory"``.
        initial_inputs: every input's value at the start, for ``spans``.

    Raises:
        InvalidParameter: inconsistent settings (unknown input, missing range,
            wrong grid size, ...).
    """
    available = available_inputs(macro_joints, mini_joints, task_dim)
    names = expand_inputs(settings.inputs, macro_joints, mini_joints, task_dim)
    ranges = resolve_ranges(
        settings, macro_joints, mini_joints, task_dim, initial_inputs
    )
    inputs = NetworkInputs(names, available, ranges, dt)
    d = inputs.size
    placement = settings.centers
    if placement == "auto":
        counts = settings.grid or (3,) * d
        placement = "grid" if int(np.prod(counts)) <= AUTO_GRID_MAX_UNITS else "halton"
    if placement == "grid":
        counts = settings.grid or (3,) * d
        if len(counts) != d:
            raise InvalidParameter(
                "grid", list(counts), f"needs one count per input ({d}: {names})"
            )
        centers = grid_centers(counts)
        width = settings.width or grid_width(counts)
    elif placement == "halton":
        centers = halton_centers(settings.n_units, d)
        width = settings.width or nearest_neighbour_width(centers)
    elif placement == "trajectory":
        if trajectory_inputs is None:
            raise InvalidParameter(
                "centers", "trajectory", "needs recorded inputs (set 'trajectory')"
            )
        samples = inputs.normalize(np.asarray(trajectory_inputs, dtype=float))
        centers = trajectory_centers(
            samples, settings.n_units, settings.trajectory_seed
        )
        width = settings.width or nearest_neighbour_width(centers)
    else:
        raise InvalidParameter(
            "centers",
            settings.centers,
            f"must be one of {', '.join(CENTER_PLACEMENTS)}",
        )
    return RBFNetwork(centers, width, task_dim, bias=settings.bias), inputs


def build_rbf_decoupler(
    settings: RBFSettings,
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
    dt: float,
    trajectory_inputs: np.ndarray | None = None,
    initial_inputs: Mapping[str, float] | None = None,
) -> AdaptiveDecoupler:
    """The paper's adaptive decoupler (eqs. 17-19, 29-30) from ``settings``.

    Arguments as :func:`build_network`.
    """
    network, inputs = build_network(
        settings,
        macro_joints,
        mini_joints,
        task_dim,
        dt,
        trajectory_inputs,
        initial_inputs,
    )
    law = SigmaModificationLaw(
        settings.adaptation_gain, settings.sigma, dt, task_dim, settings.integration
    )
    return AdaptiveDecoupler(network, law, inputs, settings.order)


@dataclass(frozen=True)
class PredictionErrorSettings(RBFSettings):
    """Settings of mmnn's default decoupler (see :mod:`.prediction_error`).

    The RBF keys (inputs, ranges, spans, centres, widths) are those of
    :class:`RBFSettings`; the adaptation keys of the paper's law are not used.

    Attributes:
        modulators: signals multiplying the RBF units; default the macro's
            joint accelerations. Scaled by their declared range or span if
            one is given, else used in their own units.
        filter_cutoff: cut-off of the prediction-error filter F [Hz].
        memory: forgetting time of the least squares [s].
        initial_covariance: initial covariance p0 of the least squares.

    The defaults were selected on the realistic scenarios with noise seed 1
    (``examples/select_default_decoupler.py``); results are reported on
    seed 2.
    """

    modulators: tuple[str, ...] = ("a[macro]",)
    filter_cutoff: float = 1.0
    memory: float = 10.0
    initial_covariance: float = 10.0


def build_prediction_error_decoupler(
    settings: PredictionErrorSettings,
    macro_joints: Sequence[str],
    mini_joints: Sequence[str],
    task_dim: int,
    dt: float,
    kp,
    kd,
    lam,
    latency: int = 0,
    trajectory_inputs: np.ndarray | None = None,
    initial_inputs: Mapping[str, float] | None = None,
) -> PredictionErrorDecoupler:
    """The default decoupler (prediction error, RLS) from the mini's own gains.

    Args:
        settings: decoupler settings.
        macro_joints: macro joint names.
        mini_joints: mini joint names.
        task_dim: task dimension m.
        dt: control period [s].
        kp: the mini's task stiffness [1/s^2].
        kd: the mini's task damping [1/s].
        lam: the mini's lambda [1/s].
        latency: the end-point sensor's latency [control steps].
        trajectory_inputs: as :func:`build_network`.
        initial_inputs: as :func:`build_network`.
    """
    network, inputs = build_network(
        settings,
        macro_joints,
        mini_joints,
        task_dim,
        dt,
        trajectory_inputs,
        initial_inputs,
    )
    names = expand_inputs(settings.modulators, macro_joints, mini_joints, task_dim)
    declared = resolve_ranges(
        settings, macro_joints, mini_joints, task_dim, initial_inputs
    )
    ranges = {name: declared.get(name, (-1.0, 1.0)) for name in names}
    modulators = NetworkInputs(
        names, available_inputs(macro_joints, mini_joints, task_dim), ranges, dt
    )
    return PredictionErrorDecoupler(
        ModulatedRegressor(network, inputs, modulators),
        kp,
        kd,
        lam,
        dt,
        latency=latency,
        filter_cutoff=settings.filter_cutoff,
        memory=settings.memory,
        initial_covariance=settings.initial_covariance,
    )
