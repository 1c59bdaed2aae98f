"""``mmnn run``: one scenario and its no-decoupler twin, written with its figures."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidParameter
from ..experiments import build_model, load_scenario, run_scenario, with_decoupler
from ..experiments.runner import RunResult
from ..experiments.scenario import Scenario
from ..experiments.window import warn_short_window
from ..networks.supervisor import describe
from ..outputs import check_output_directory, check_output_file
from ._progress import progress_bar


@dataclass
class RunOutcome:
    """What :func:`run` did.

    Attributes:
        result: the run (and its twin, ``result.baseline``).
        out: the output directory.
        recording: the meshcat animation written, or None.
        model: the arm (for the live viewer).
    """

    result: RunResult
    out: Path
    recording: object | None = None
    model: object | None = None

    def summary_lines(self) -> list[str]:
        """What the command prints: the error, the reduction, the files."""
        result, m = self.result, self.result.metrics
        scenario = result.scenario
        lines = [
            f"{scenario.name} [{scenario.decoupler.kind}]  seed {m.seed}",
            f"  RMS error {m.rms_error_m * 1e6:.4g} um, max {m.max_error_m * 1e6:.4g}"
            f" um over {m.window_s[0]:g}-{m.window_s[1]:g} s; macro amplitude "
            f"{m.macro_amplitude_rad:.4g} rad",
        ]
        if result.baseline is not None:
            b = result.baseline.metrics
            lines.append(
                f"  without decoupler: RMS {b.rms_error_m * 1e6:.4g} um, flange "
                f"{b.flange_peak_to_peak_m * 1e3:.2f} mm peak to peak  ->  "
                f"RMS(none)/RMS({scenario.decoupler.kind}) = {result.reduction:.1f}"
            )
        if result.baseline_diverged is not None:
            twin = result.baseline_diverged
            lines.append(
                f"  the no-decoupler twin diverged at t = {twin.t:.4g} s "
                "(no reduction factor)"
            )
        if result.supervisor is not None:  # totals, the first action's when and why
            lines += [f"  {line}" for line in describe(result.supervisor, limit=1)]
        for check in result.lyapunov:
            lines.append(
                f"  Lyapunov ({check.axis}): |e_v| max {check.max_filtered_error:.3g} "
                f"<= bound (38) {check.bound_38:.3g}: {check.inside_38}; |e| max "
                f"{check.max_error:.3g} <= bound (41) {check.bound_41:.3g}: "
                f"{check.inside_41}"
            )
        lines.append(
            f"  {m.steps} steps in {m.wall_time_s:.2f} s; results in {self.out}/"
        )
        if self.recording is not None:
            lines.append(f"  animation: {self.recording.describe()}")
        return lines


def scenario_with(
    scenario: str | Path | Scenario,
    decoupler: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    engine: str | None = None,
) -> Scenario:
    """A scenario (a name, a file or one loaded) with the usual overrides."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if decoupler is not None:
        scenario = with_decoupler(scenario, decoupler)
    if seed is not None:
        scenario = scenario.replace(seed=seed)
    if duration is not None:
        scenario = scenario.with_duration(duration)
    if engine is not None:
        scenario = scenario.replace(
            plant=dataclasses.replace(scenario.plant, engine=engine)
        )
    return scenario


def default_out(command: str, name: str) -> Path:
    """A command's output directory when none is given: ``results/<command>/<name>``."""
    return Path("results") / command / Path(str(name)).stem


def run(
    scenario: str | Path | Scenario,
    out: str | Path | None = None,
    *,
    decoupler: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    baseline: bool = True,
    html: str | Path | None = None,
    fps: float = 30.0,
    magnify: float | None = None,
    progress=False,
    engine: str | None = None,
) -> RunOutcome:
    """Run a scenario (and its no-decoupler twin) and write its results.

    ``out`` gets ``metrics.json``, ``timeseries.npz`` and the run's figures,
    committed as a whole (see :class:`mmnn.outputs.OutputDirectory`).

    Args:
        scenario: a shipped scenario's name, a file, or a loaded scenario.
        out: the output directory; ``results/run/<name>`` by default.
        decoupler: run this decoupler type instead of the scenario's.
        seed: override the scenario's seed.
        duration: override its duration [s] (the metrics window scales).
        baseline: also run the no-decoupler twin.
        html: also write a meshcat animation to this file (inside ``out``
            it is part of the output).
        fps: the animation's frame rate [1/s].
        magnify: its error magnification (default: automatic).
        progress: True for a bar on stderr, a tqdm bar, or a callback
            ``(done, total)`` of the steps.
        engine: what integrates the true arm (``"pinocchio"``, ``"mujoco"``),
            instead of the scenario's ``[plant] engine``.

    Raises:
        MmnnError: bad settings or outputs (before any run); a run that
            diverged (its partial log written).
    """
    scenario = scenario_with(scenario, decoupler, seed, duration, engine)
    out = check_output_directory(
        out if out is not None else default_out("run", scenario.name)
    )
    if html is not None:
        html = check_output_file(html, "--html")
        inside = _inside(html, out)
        if html.resolve() == out.resolve() or inside in _OWN_FILES:
            raise InvalidParameter(
                "--html", str(html), f"would overwrite the run's own file in {out}"
            )
        if inside is not None and (html.suffix != ".html" or inside.parts[0] == "."):
            # inside the output it joins it: never in place of a figure or data
            raise InvalidParameter(
                "--html",
                str(html),
                f"inside {out}, the animation must be a .html file of its own",
            )
    model = build_model(scenario)
    if html is not None:  # what the animation needs, before the run
        from ..model.geometry import VisualGeometry

        if fps > 1.0 / scenario.dt + 1e-9:
            raise InvalidParameter(
                "--fps",
                fps,
                f"exceeds the run's {1.0 / scenario.dt:g} steps per second",
            )
        VisualGeometry(model)  # every visual readable, its meshes there
    warn_short_window(scenario)  # once the inputs pass, before the output and runs
    twin = baseline and scenario.decoupler.kind != "none"
    steps = round(scenario.duration / scenario.dt) * (2 if twin else 1)
    inside = _inside(html, out) if html is not None else None
    recorded = []

    def figures(result: RunResult, directory: Path) -> None:
        from ..visualization import plot_run

        twin_log = result.baseline.log if result.baseline is not None else None
        plot_run(
            result.log,
            directory,
            baseline=twin_log,
            coupling=result.coupling,
            case=scenario.decoupler.kind,
            window=scenario.metrics_window,
        )
        if inside is not None:  # the animation belongs to the output
            recorded.append(_record(model, result, directory / inside, fps, magnify))

    with progress_bar(progress, steps, "step", scenario.name) as bar:
        result = run_scenario(
            scenario,
            bar.steps,
            baseline=baseline,
            out_dir=out,
            model=model,
            extra=figures,
        )
    recording = None
    if html is not None and inside is None:
        recording = _record(model, result, Path(html), fps, magnify)
    elif html is not None:  # staged, then moved with the rest: where it is now
        recording = dataclasses.replace(recorded[0], path=out / inside)
    return RunOutcome(result, out, recording, model)


#: The files a run writes into its output directory.
_OWN_FILES = {
    Path("metrics.json"),
    Path("timeseries.npz"),
    Path("baseline_timeseries.npz"),
    Path("manifest.json"),
    Path("timeseries_partial.npz"),
}


def _inside(path, root: Path) -> Path | None:
    """``path`` relative to ``root`` if it lies inside it, else None."""
    try:
        return Path(path).expanduser().resolve().relative_to(root.resolve())
    except ValueError:
        return None


def _record(model, result: RunResult, path: Path, fps: float, magnify):
    """The run (and its twin) as a meshcat animation at ``path``."""
    from ..visualization.meshcat_recorder import record_html

    twin = result.baseline.log if result.baseline is not None else None
    return record_html(model, result.log, path, twin, fps=fps, magnify=magnify)
