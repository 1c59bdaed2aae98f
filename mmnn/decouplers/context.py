"""What a decoupler may be built from: the mini's side of the cell only."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..networks.inputs import InputSpace, NetworkInputs

#: The inputs a decoupler reads when a scenario names none: the macro's
#: joint angles and velocities, the coupling's main drivers.
DEFAULT_INPUTS: tuple[str, ...] = ("q[macro]", "v[macro]")


@dataclass(frozen=True)
class DecouplerContext:
    """Everything a decoupler builder is given.

    Nothing here describes the macro's inertia or the true plant: the input
    space (signal names), the selected inputs with their declared ranges,
    the mini's own gains, the control period and what the mini knows of its
    sensors' timing.

    Attributes:
        space: the arm's input space.
        inputs: selected inputs (groups allowed).
        ranges: declared range per single input (ranges and spans resolved).
        dt: control period [s].
        kp: the mini's task stiffness per axis, (m,) [1/s^2].
        kd: the mini's task damping per axis, (m,) [1/s].
        lam: the mini's filtered-error bandwidth per axis, (m,) [1/s].
        end_point_latency: the end-point sensor's latency [control steps].
        source_dir: directory relative paths in settings are resolved from.
    """

    space: InputSpace
    dt: float
    kp: np.ndarray
    kd: np.ndarray
    lam: np.ndarray
    inputs: tuple[str, ...] = DEFAULT_INPUTS
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    end_point_latency: int = 0
    source_dir: Path | None = None

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.space.task_dim

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mini's ``(kp, kd, lam)``."""
        return self.kp, self.kd, self.lam

    def network_inputs(self) -> NetworkInputs:
        """The selected inputs with their normalisation."""
        return self.space.select(self.inputs, self.ranges, self.dt)

    def resolve(self, path: str) -> Path:
        """A path from the settings, relative to :attr:`source_dir` if it is there."""
        candidate = Path(path).expanduser()
        if not candidate.is_absolute() and self.source_dir is not None:
            local = self.source_dir / candidate
            if local.exists():
                return local
        return candidate
