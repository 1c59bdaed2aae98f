"""What ``mmnn cell`` is asked for, its defaults, and the design it gives."""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...errors import InvalidParameter
from ...resources import resolve_urdf, urdf_dir
from .interfaces import INTERFACES

if TYPE_CHECKING:
    from .interfaces import InterfacePreset
    from .posture import Posture
    from .structure import MacroStructure

#: The shipped mini a cell carries by default.
DEFAULT_MINI = "mini_spatial_3dof.urdf"
#: The macro's closed-loop bandwidth [Hz] and damping ratio by default.
DEFAULT_BANDWIDTH_HZ = 8.0
DEFAULT_DAMPING = 0.7
#: The kinds of shaking, and their default frequency [Hz] (a sine's
#: frequency; the filtered noise's cut-off).
DISTURBANCES = {"sine": 1.0, "random": 5.0}
#: The filtered noise's Butterworth order and sample rate [Hz].
NOISE_ORDER = 2
NOISE_RATE_HZ = 1000.0
#: Peak-to-peak flange motion the amplitude rule aims at [m], and the band a
#: sized cell is held to [m].
TARGET_FLANGE_M = 0.010
FLANGE_BAND_M = (0.005, 0.020)
#: Most runs of the amplitude rule.
SIZING_RUNS = 6
#: Run length [s], step [s] (the metrics window is the second half).
DURATION_S = 10.0
DT_S = 0.001
#: The mini's task-space law, as every shipped scenario: kp [1/s^2], kd
#: [1/s], lambda [1/s].
MINI_LAW = (400.0, 40.0, 20.0)
#: The shipped minis' postures [rad] (the shipped scenarios').
MINI_POSTURES = {"mini_spatial_3dof.urdf": (0.0, 0.6, -1.2)}
#: Candidates of the posture search, and its (fixed) seed.
POSTURE_CANDIDATES = 512
POSTURE_SEED = 0
#: A floating robot whose root body outweighs its arm this many times is a
#: vehicle (see :func:`check_serial_macro`).
VEHICLE_MASS_RATIO = 2.0
#: The cap of a macro joint's damping on its effective inertia m:
#: kd <= 0.5 m/dt (see :func:`macro_gains`; 2 is the sampled loop's limit).
SAMPLED_DAMPING = 0.5
#: The highest macro bandwidth accepted [Hz]: with 1 ms steps a sampled PD
#: loop much above it is no longer the continuous design.
MAX_BANDWIDTH_HZ = 50.0


@dataclass(frozen=True)
class CellRequest:
    """What ``mmnn cell`` is asked for (see :func:`mmnn.cell`).

    Attributes:
        macro: an example-robot-data name or a URDF path.
        attach: the macro link carrying the mini.
        interface: a key of :data:`INTERFACES`.
        mini: the mini's URDF (a path or a shipped name).
        disturbance: ``"sine"`` or ``"random"``.
        frequency: the sine's frequency, or the noise's cut-off [Hz]; None:
            :data:`DISTURBANCES`' default.
        amplitude: the sine's amplitude or the noise's RMS on each joint
            [N m]; None: sized by the rule.
        joints: the macro joints shaken; None: the two of most mobility.
        q0: the macro's angles, or every joint's (macro then mini) [rad];
            None: searched.
        seed: the scenario's seed (noise).
        bandwidth: the macro's closed-loop bandwidth [Hz].
        damping: its damping ratio.
        duration: the run's length [s] (metrics over the second half).
    """

    macro: str
    attach: str
    interface: str
    mini: str = DEFAULT_MINI
    disturbance: str = "sine"
    frequency: float | None = None
    amplitude: float | None = None
    joints: tuple[str, ...] | None = None
    q0: tuple[float, ...] | None = None
    seed: int = 1
    bandwidth: float = DEFAULT_BANDWIDTH_HZ
    damping: float = DEFAULT_DAMPING
    duration: float = DURATION_S

    def __post_init__(self):
        if self.interface not in INTERFACES:
            raise InvalidParameter(
                "--interface", self.interface, f"one of {', '.join(INTERFACES)}"
            )
        if self.disturbance not in DISTURBANCES:
            raise InvalidParameter(
                "--disturbance", self.disturbance, f"one of {', '.join(DISTURBANCES)}"
            )
        if self.frequency is not None:
            _positive(self.frequency, "--frequency")
            if self.disturbance == "random" and self.frequency >= 0.5 * NOISE_RATE_HZ:
                raise InvalidParameter(
                    "--frequency",
                    self.frequency,
                    f"the noise's cut-off must be below {0.5 * NOISE_RATE_HZ:g} Hz "
                    f"(Nyquist of its {NOISE_RATE_HZ:g} Hz samples)",
                )
        if self.amplitude is not None:
            _positive(self.amplitude, "--amplitude")
        _positive(self.bandwidth, "--bandwidth")
        if self.bandwidth > MAX_BANDWIDTH_HZ:
            raise InvalidParameter(
                "--bandwidth",
                self.bandwidth,
                f"at most {MAX_BANDWIDTH_HZ:g} Hz (a joint loop sampled every "
                f"{DT_S * 1e3:g} ms)",
            )
        _positive(self.damping, "--damping")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InvalidParameter("--seed", self.seed, "an integer >= 0")
        if self.seed < 0:
            raise InvalidParameter("--seed", self.seed, "an integer >= 0")
        _positive(self.duration, "duration")
        steps = self.duration / DT_S
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 2:
            raise InvalidParameter(
                "duration", self.duration, f"a whole number (>= 2) of {DT_S} s steps"
            )
        if self.joints is not None:
            if not self.joints:
                raise InvalidParameter("--joints", [], "name at least one joint")
            if len(set(self.joints)) != len(self.joints):
                raise InvalidParameter(
                    "--joints", list(self.joints), "a joint is named twice"
                )
        if self.q0 is not None:
            try:
                values = np.asarray(self.q0, dtype=float)
            except (TypeError, ValueError):
                values = np.array([np.nan])
            if values.ndim != 1 or not values.size or not np.all(np.isfinite(values)):
                raise InvalidParameter("--q0", list(self.q0), "finite angles [rad]")

    @property
    def frequency_hz(self) -> float:
        """The frequency or cut-off used [Hz]."""
        if self.frequency is not None:
            return float(self.frequency)
        return DISTURBANCES[self.disturbance]

    def command_line(self, out: str | Path) -> str:
        """The ``mmnn cell`` command that asks for this cell (options given only)."""
        words = ["mmnn", "cell", "--macro", self.macro, "--attach", self.attach]
        if self.mini != DEFAULT_MINI:
            words += ["--mini", self.mini]
        words += ["--interface", self.interface, "--disturbance", self.disturbance]
        if self.frequency is not None:
            words += ["--frequency", f"{self.frequency:g}"]
        if self.amplitude is not None:
            words += ["--amplitude", f"{self.amplitude:g}"]
        if self.joints is not None:
            words += ["--joints", *self.joints]
        if self.q0 is not None:
            words += ["--q0", *(f"{x:g}" for x in self.q0)]
        words += ["--seed", str(self.seed)]
        if self.bandwidth != DEFAULT_BANDWIDTH_HZ:
            words += ["--bandwidth", f"{self.bandwidth:g}"]
        if self.damping != DEFAULT_DAMPING:
            words += ["--damping", f"{self.damping:g}"]
        words += ["--out", str(out)]
        return shlex.join(words)


@dataclass
class CellDesign:
    """Every number of a cell, and the scenario file that holds them.

    Attributes:
        request: what was asked for.
        name: the scenario's name.
        structure: the macro's tree.
        interface: the joint path's preset.
        posture: q0 and its scores.
        inertia: the composed cell's diagonal macro inertia at q0 [kg m^2].
        effective: each macro joint's effective inertia 1/(M^-1)_jj at q0,
            the mini's joints free [kg m^2] (:func:`macro_gains`' guard).
        kp: the macro's stiffness [N m/rad].
        kd: its damping [N m s/rad].
        joints: the macro joints shaken.
        mobility: flange displacement per N m on each shaken joint [m/(N m)].
        amplitude: the torque amplitude (a sine's) or RMS (noise) [N m].
        amplitude_rule: ``"given"`` or ``"sized"``.
        flange_peak_to_peak_m: the flange's motion with no decoupler over the
            sizing run's window [m] (None when the amplitude was given).
        sizing_runs: runs the amplitude rule made.
        text: the scenario TOML.
    """

    request: CellRequest
    name: str
    structure: MacroStructure
    interface: InterfacePreset
    posture: Posture
    inertia: np.ndarray
    effective: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    joints: tuple[str, ...]
    mobility: np.ndarray
    amplitude: float
    amplitude_rule: str
    flange_peak_to_peak_m: float | None
    sizing_runs: int
    text: str = ""


def is_shipped(urdf: str | Path) -> bool:
    """Whether a URDF is one shipped in mmnn's ``urdf/``."""
    return resolve_urdf(urdf).resolve().parent == urdf_dir().resolve()


def significant(value: float, digits: int = 6) -> float:
    """``value`` rounded to ``digits`` significant digits (as written)."""
    return float(f"{value:.{digits}g}")


def _positive(value, option: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(option, value, "a finite number > 0") from None
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0.0):
        raise InvalidParameter(option, value, "a finite number > 0")
    return number
