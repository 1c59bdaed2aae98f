"""Disturbance rejection against frequency: a sweep of the sinusoid.

The scenario's sinusoidal disturbance is run at each frequency with no
decoupler and with each decoupler; the *attenuation* of a case is
RMS(none) / RMS(case) of the true end-point error over the metrics window
(the reduction factor of :func:`mmnn.experiments.reduction_factor`, as a
function of frequency). Amplitude, phase and everything else stay as the
scenario sets them.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import json_safe
from ..decouplers import DECOUPLERS, LEAGUE
from ..errors import InvalidParameter, ScenarioError
from ..outputs import write_atomic, write_text_atomic
from .scenario import Scenario
from .sweep import patched, run_point
from .window import warn_short_window

#: 12 log-spaced frequencies from 0.3 to 10 Hz [Hz]: the lowest's three
#: periods fit the shipped scenarios' 10 s metrics window
#: (:mod:`mmnn.experiments.window`).
DEFAULT_FREQUENCIES: tuple[float, ...] = tuple(
    float(f) for f in np.round(np.geomspace(0.3, 10.0, 12), 4)
)
#: The league without the non-causal floor.
DEFAULT_CASES = tuple(case for case in LEAGUE if case != "floor")


@dataclass(frozen=True)
class FrequencySweep:
    """RMS errors of each case at each disturbance frequency.

    Attributes:
        scenario: the scenario's name.
        frequencies: disturbance frequencies [Hz].
        rms: per case, the RMS error at each frequency [m] (NaN: diverged).
        window: metrics window [s].
        disturbance: index of the swept ``[[disturbance]]`` entry.
    """

    scenario: str
    frequencies: tuple[float, ...]
    rms: dict[str, tuple[float, ...]]
    window: tuple[float, float]
    disturbance: int = 0

    @property
    def attenuation(self) -> dict[str, tuple[float, ...]]:
        """RMS(none) / RMS(case) per frequency, for every case but none."""
        base = np.array(self.rms["none"], dtype=float)
        out = {}
        for case, values in self.rms.items():
            if case == "none":
                continue
            values = np.array(values, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = base / values  # NaN where a run diverged
            ratio[values == 0] = math.inf
            out[case] = tuple(float(r) for r in ratio)
        return out

    def to_dict(self) -> dict:
        """JSON-ready content of ``frequency_sweep.json``."""
        return json_safe(
            {
                "scenario": self.scenario,
                "disturbance": self.disturbance,
                "window_s": list(self.window),
                "frequencies_hz": list(self.frequencies),
                "rms_error_m": {k: list(v) for k, v in self.rms.items()},
                "attenuation": {k: list(v) for k, v in self.attenuation.items()},
            }
        )

    def table(self) -> str:
        """The attenuation per frequency as aligned text columns."""
        attenuation = self.attenuation
        lines = [
            f"{self.scenario}: RMS(none)/RMS(case), metrics over "
            f"{self.window[0]:g}-{self.window[1]:g} s",
            "frequency [Hz]  " + "  ".join(f"{case:>10s}" for case in attenuation),
        ]
        for i, frequency in enumerate(self.frequencies):
            row = "  ".join(f"{values[i]:10.3g}" for values in attenuation.values())
            lines.append(f"{frequency:14.4g}  {row}")
        return "\n".join(lines)

    def write(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``frequency_sweep.json`` and ``frequency_sweep.csv``.

        The CSV has one row per frequency: ``frequency_hz``, then
        ``rms_<case>_m`` for each case and ``attenuation_<case>``.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "json": out / "frequency_sweep.json",
            "csv": out / "frequency_sweep.csv",
        }
        write_text_atomic(paths["json"], json.dumps(self.to_dict(), indent=2) + "\n")
        attenuation = self.attenuation
        header = ["frequency_hz"]
        header += [f"rms_{case}_m" for case in self.rms]
        header += [f"attenuation_{case}" for case in attenuation]

        def write_csv(temporary: Path) -> None:
            with temporary.open("w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(header)
                for i, frequency in enumerate(self.frequencies):
                    row = [f"{frequency:g}"]
                    row += [f"{values[i]:.6e}" for values in self.rms.values()]
                    row += [f"{values[i]:.6g}" for values in attenuation.values()]
                    writer.writerow(row)

        write_atomic(paths["csv"], write_csv)
        return paths


def frequency_sweep(
    scenario: Scenario,
    frequencies: Sequence[float] | None = None,
    cases: Sequence[str] = DEFAULT_CASES,
    disturbance: int = 0,
    duration: float | None = None,
    workers: int | None = None,
    progress=None,
) -> FrequencySweep:
    """Run the scenario's sinusoid at each frequency, for each case.

    Args:
        scenario: a scenario with a sinusoidal ``[[disturbance]]`` entry.
        frequencies: disturbance frequencies [Hz], positive; by default
            :data:`DEFAULT_FREQUENCIES`.
        cases: decoupler types; ``"none"`` is always run (it is the
            reference of the attenuation).
        disturbance: index of the sinusoid entry to sweep.
        duration: override the run length [s]; the metrics window is scaled
            with it.
        workers: processes (default: the core count; see
            :func:`mmnn.studies.parallel.map_runs`); the results are the same.
        progress: True (a bar on stderr), False, a tqdm bar, or a callback
            ``progress(done, total)`` after each run.

    Raises:
        ScenarioError: the entry does not exist or is not a sinusoid.
        InvalidParameter: a frequency is not positive, or a case unknown.
    """
    entries = scenario.disturbance
    if not 0 <= disturbance < len(entries):
        raise ScenarioError(
            f"{scenario.name}: no [[disturbance]] entry {disturbance} "
            f"(it has {len(entries)})"
        )
    if entries[disturbance].type != "sinusoid":
        kinds = [d.type for d in entries]
        raise ScenarioError(
            f"{scenario.name}: [[disturbance]] {disturbance} is a "
            f"{entries[disturbance].type!r}, not a sinusoid; entries: {kinds}"
        )
    if duration is not None:
        if not (np.isfinite(duration) and duration > 0):
            raise InvalidParameter("duration", duration, "must be positive [s]")
        scale = duration / scenario.duration
        start, stop = scenario.metrics_window
        scenario = dataclasses.replace(
            scenario, duration=duration, metrics_window=(start * scale, stop * scale)
        )
    frequencies = tuple(
        float(f) for f in (DEFAULT_FREQUENCIES if frequencies is None else frequencies)
    )
    if not frequencies or not all(np.isfinite(f) and f > 0 for f in frequencies):
        raise InvalidParameter(
            "frequencies", list(frequencies), "give one or more positive values [Hz]"
        )
    nyquist = 0.5 / scenario.dt
    for f in frequencies:  # before any run: a worker's error comes late
        if not f < nyquist:
            raise InvalidParameter(
                "frequencies",
                f,
                f"must be below the Nyquist frequency {nyquist:g} Hz"
                f" of dt = {scenario.dt:g} s",
            )
    warn_short_window(scenario, frequencies)  # before any run
    for case in cases:
        if case not in DECOUPLERS:
            raise InvalidParameter("cases", case, f"must be in {', '.join(DECOUPLERS)}")
    cases = ("none", *(c for c in dict.fromkeys(cases) if c != "none"))
    key = f"disturbance.{disturbance}.frequency"
    points = [
        {"decoupler.type": case, key: frequency}
        for case in cases
        for frequency in frequencies
    ]
    from ..studies.parallel import map_runs

    scenarios = [patched(scenario, point) for point in points]
    results = map_runs(run_point, scenarios, workers, progress)
    rms: dict[str, list[float]] = {case: [] for case in cases}
    for point, result in zip(points, results, strict=True):
        value = math.nan if result.get("diverged") else result["rms_error_m"]
        rms[point["decoupler.type"]].append(float(value))
    return FrequencySweep(
        scenario=scenario.name,
        frequencies=frequencies,
        rms={case: tuple(values) for case, values in rms.items()},
        window=tuple(scenario.metrics_window),
        disturbance=disturbance,
    )
