"""The amplitude rule: runs with no decoupler, scaled to the flange target."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from ...errors import CellError, SimulationDiverged
from .request import (
    DT_S,
    FLANGE_BAND_M,
    SIZING_RUNS,
    TARGET_FLANGE_M,
    CellDesign,
    CellRequest,
    significant,
)
from .scenario_text import cell_toml


def size_amplitude(design: CellDesign, model, paths: dict, guess: float):
    """The amplitude rule: runs with no decoupler, scaled to the target.

    From ``guess``, each run's amplitude is scaled by target / measured
    until the flange's motion is within 10 % of :data:`TARGET_FLANGE_M`. A
    run that diverges halves the step towards it (the cell is not linear
    there); the result is the last amplitude that ran, and its motion must
    lie in :data:`FLANGE_BAND_M`.

    Returns:
        ``(amplitude [N m], flange peak to peak at it [m], runs)``.

    Raises:
        CellError: no amplitude in the band ran without diverging, or the
            flange does not move.
    """
    from ..runner import compute_run

    request = design.request
    amplitude, good, bad, runs, last = guess, None, None, 0, None
    while runs < SIZING_RUNS:
        runs += 1
        design.amplitude = amplitude
        scenario = _scenario_of(cell_toml(design, model, paths, Path("sizing.toml")))
        scenario = replace(scenario, decoupler=scenario.decoupler.with_type("none"))
        try:
            result = compute_run(
                _sizing_window(scenario, request), baseline=False, model=model
            )
        except SimulationDiverged as err:
            bad, last = amplitude, err
            amplitude = significant(
                0.5 * (amplitude + good[0]) if good else amplitude / 2, 4
            )
            continue
        measured = float(result.metrics.flange_peak_to_peak_m)
        if not (math.isfinite(measured) and measured > 0.0):
            raise CellError(
                f"the flange does not move under {amplitude:.4g} N m on "
                f"{', '.join(design.joints)}; choose other --joints"
            )
        good = (amplitude, measured)
        if abs(measured / TARGET_FLANGE_M - 1.0) <= 0.1:
            break
        amplitude = significant(amplitude * TARGET_FLANGE_M / measured, 4)
        if bad is not None and amplitude >= bad:
            amplitude = significant(0.5 * (good[0] + bad), 4)
    low, high = FLANGE_BAND_M
    if good is None or not low <= good[1] <= high:
        where = ""
        if bad is not None:
            where = f" (diverged at {bad:.4g} N m, t = {last.t:.3g} s)"
        moved = f"; it ran at {good[0]:.4g} N m: {good[1] * 1e3:.3g} mm" if good else ""
        raise CellError(
            f"the amplitude rule found no torque on {', '.join(design.joints)} that "
            f"moves the flange {low * 1e3:g}-{high * 1e3:g} mm peak to peak with no "
            f"decoupler in {runs} runs{where}{moved}: the macro's "
            f"[macro_controller] PD (--bandwidth {request.bandwidth:g}, --damping "
            f"{request.damping:g}) does not hold this cell so shaken; give "
            "--amplitude, other --joints or another --q0"
        )
    return good[0], good[1], runs


def _sizing_window(scenario, request: CellRequest):
    """A sine's sizing run: 1 s to settle, then two periods measured."""
    if request.disturbance != "sine":
        return scenario
    period = 1.0 / request.frequency_hz
    stop = round((1.0 + 2.0 * period) / DT_S) * DT_S
    start = round(1.0 / DT_S) * DT_S
    return scenario.replace(duration=stop, metrics_window=(start, stop))


def _scenario_of(text: str):
    """The scenario a TOML text holds, checked as ``load_scenario`` does."""
    from ...config import tomllib
    from ..scenario import scenario_from_table

    return scenario_from_table(tomllib.loads(text), "mmnn cell")
