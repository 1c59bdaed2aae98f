"""How a study's dotted paths read on a figure or a page: a name and a unit.

One table, :data:`PARAMETERS`, names the scenario settings a study varies
(the dotted paths of :mod:`.paths`): ``sensor.end_point.latency_s`` reads
"end-point latency [ms]", its values in milliseconds. A ``*`` in a pattern
stands for one part of the path (a disturbance's index, a link's or a
joint's name, a decoupler type) and ``{0}`` in the name for what it matched.
A path the table does not hold reads as its last parts in words, with the
unit its name's suffix gives (``_s``, ``_m``, ``_hz``) or none.
"""

from __future__ import annotations

from dataclasses import dataclass
from fnmatch import fnmatchcase


@dataclass(frozen=True)
class ParameterLabel:
    """A setting as shown.

    Attributes:
        name: what it is, in words.
        unit: the unit it is shown in ("" for a number without one).
        scale: shown value = file value x scale (the files hold SI units).
    """

    name: str
    unit: str = ""
    scale: float = 1.0

    @property
    def axis(self) -> str:
        """An axis label: ``"end-point latency [ms]"``."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name


#: Dotted path pattern -> (name, shown unit, scale from the file's unit).
PARAMETERS: dict[str, tuple[str, str, float]] = {
    "seed": ("seed", "", 1.0),
    "duration": ("duration", "s", 1.0),
    "dt": ("step", "ms", 1e3),
    "error_bound": ("divergence bound", "mm", 1e3),
    "disturbance.*.frequency": ("disturbance frequency", "Hz", 1.0),
    "disturbance.*.amplitude": ("disturbance amplitude", "N m", 1.0),
    "disturbance.*.rms": ("disturbance RMS", "N m", 1.0),
    "disturbance.*.cutoff": ("disturbance cut-off", "Hz", 1.0),
    "disturbance.*.phase": ("disturbance phase", "rad", 1.0),
    "sensor.end_point.noise_m": ("end-point noise (std)", "µm", 1e6),
    "sensor.end_point.latency_s": ("end-point latency", "ms", 1e3),
    "sensor.end_point.rate_hz": ("end-point rate", "Hz", 1.0),
    "sensor.end_point.velocity_cutoff_hz": ("end-point velocity cut-off", "Hz", 1.0),
    "sensor.*_joints.latency_s": ("{0} latency", "ms", 1e3),
    "sensor.*_joints.rate_hz": ("{0} rate", "Hz", 1.0),
    "sensor.*_joints.counts_per_rev": ("{0} encoder counts per rev", "", 1.0),
    "sensor.*_joints.velocity_cutoff_hz": ("{0} velocity cut-off", "Hz", 1.0),
    "sensor.imu.latency_s": ("IMU latency", "ms", 1e3),
    "sensor.imu.rate_hz": ("IMU rate", "Hz", 1.0),
    "sensor.imu.bandwidth_hz": ("IMU bandwidth", "Hz", 1.0),
    "plant.payload.mass": ("payload mass", "kg", 1.0),
    "plant.model_error.mass_factor.*": ("{0} mass factor", "", 1.0),
    "plant.model_error.inertia_factor.*": ("{0} inertia factor", "", 1.0),
    "plant.friction.viscous.*": ("viscous friction, {0}", "N m s/rad", 1.0),
    "plant.friction.coulomb.*": ("Coulomb friction, {0}", "N m", 1.0),
    "plant.actuators.bandwidth_hz": ("actuator bandwidth", "Hz", 1.0),
    "plant.actuators.torque_limit.*": ("torque limit, {0}", "N m", 1.0),
    "plant.flexible.frequency_hz": ("flexible mode frequency", "Hz", 1.0),
    "plant.flexible.damping_ratio": ("flexible mode damping ratio", "", 1.0),
    "decoupler.*.adaptation_gain": ("adaptation gain Γ ({0})", "1/s²", 1.0),
}

#: Units a setting's name ends with (the scenario files' convention).
_SUFFIXES = {"_s": ("s", 1.0), "_m": ("m", 1.0), "_hz": ("Hz", 1.0)}


def _words(part: str) -> str:
    """``mini_link_1`` -> ``mini link 1``; ``macro_joints`` -> ``macro joint``."""
    if part == "macro_joints":
        return "macro joint"
    if part == "mini_joints":
        return "mini joint"
    return part.replace("_", " ")


def parameter_label(path: str) -> ParameterLabel:
    """How the setting at dotted ``path`` is shown (see :data:`PARAMETERS`)."""
    parts = path.split(".")
    for pattern, (name, unit, scale) in PARAMETERS.items():
        pieces = pattern.split(".")
        if len(pieces) == len(parts) and fnmatchcase(path, pattern):
            wild = [p for p, q in zip(parts, pieces, strict=True) if "*" in q]
            if "{0}" in name:
                if pattern.startswith("sensor.*_joints"):
                    wild = [_words(parts[1])]
                name = name.format(*(_words(w) for w in wild))
            return ParameterLabel(name, unit, scale)
    last = parts[-1]
    unit, scale = "", 1.0
    for suffix, (shown, factor) in _SUFFIXES.items():
        if last.endswith(suffix):
            last, unit, scale = last[: -len(suffix)], shown, factor
            break
    context = [_words(p) for p in parts[:-1] if not p.isdigit()][-1:]
    return ParameterLabel(" ".join([*context, _words(last)]), unit, scale)
