"""The ``mmnn`` command line: thin wrappers around the library.

Sub-commands:

- ``mmnn run SCENARIO --out DIR``: one scenario (and its no-decoupler twin);
- ``mmnn paper --out DIR``: the paper's experiments A and B with every
  decoupler, the figures and the summary;
- ``mmnn view RESULT_DIR --html FILE``: a run as a meshcat animation
  (``--live``: played in meshcat's viewer on 127.0.0.1 instead);
- ``mmnn sweep-frequency SCENARIO --out DIR``: attenuation vs frequency;
- ``mmnn study STUDY.toml --out DIR``: a grid and Monte Carlo study on Dask;
- ``mmnn compare OLD NEW``: two ``mmnn paper`` directories, case by case;
- ``mmnn scenarios``: the shipped scenarios.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from functools import partial
import logging
import math
import os
import sys
import textwrap
import time
from pathlib import Path

from ._version import __version__
from .decouplers import DECOUPLERS
from .errors import MmnnError
from .experiments.frequency import DEFAULT_CASES


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from err
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def _count(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from err
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be >= 1")
    return value


def _say(args, *lines: str) -> None:
    """Print the command's result lines, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _bar(args, total: int, unit: str, description: str):
    from .progress import ProgressBar

    enabled = not (getattr(args, "no_progress", False) or getattr(args, "quiet", False))
    return ProgressBar(total, unit, description, enabled)


def _check_animation_options(args) -> None:
    """``--html`` must be writable as a file (checked before any work)."""
    from .outputs import check_output_file

    if getattr(args, "html", None):
        check_output_file(args.html, "--html")


def cmd_run(args) -> int:
    """``mmnn run``: run one scenario, write metrics, time series and plots."""
    from .experiments import build_model, load_scenario, run_scenario, with_decoupler
    from .outputs import check_output_directory

    out = check_output_directory(args.out)
    _check_animation_options(args)
    scenario = load_scenario(args.scenario)
    if args.decoupler is not None:
        scenario = with_decoupler(scenario, args.decoupler)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    model = build_model(scenario)
    baseline_run = not args.no_baseline and scenario.decoupler.kind != "none"
    steps = round(scenario.duration / scenario.dt) * (2 if baseline_run else 1)
    html_inside = _inside(args.html, out) if args.html else None
    recorded = []  # the animation written inside the staged output

    def figures(result, directory: Path) -> None:
        from .visualization import plot_run

        twin = result.baseline.log if result.baseline is not None else None
        plot_run(
            result.log,
            directory,
            baseline=twin,
            coupling=result.coupling,
            case=scenario.decoupler.kind,
            window=scenario.metrics_window,
        )
        if html_inside is not None:  # the animation belongs to the output
            recorded.append(_record(args, model, result, directory / html_inside))

    with _bar(args, steps, "step", scenario.name) as bar:
        result = run_scenario(
            scenario,
            bar.steps,
            baseline=not args.no_baseline,
            out_dir=out,
            model=model,
            extra=figures,
        )
    m = result.metrics
    lines = [
        f"{scenario.name} [{scenario.decoupler.kind}]  seed {m.seed}",
        f"  RMS error {m.rms_error_m * 1e6:.4g} um, max {m.max_error_m * 1e6:.4g} um "
        f"over {m.window_s[0]:g}-{m.window_s[1]:g} s; macro amplitude "
        f"{m.macro_amplitude_rad:.4g} rad",
    ]
    if result.baseline is not None:
        b = result.baseline.metrics
        lines.append(
            f"  without decoupler: RMS {b.rms_error_m * 1e6:.4g} um, flange "
            f"{b.flange_peak_to_peak_m * 1e3:.2f} mm peak to peak  ->  "
            f"RMS(none)/RMS({scenario.decoupler.kind}) = {result.reduction:.1f}"
        )
    for check in result.lyapunov:
        lines.append(
            f"  Lyapunov ({check.axis}): |e_v| max {check.max_filtered_error:.3g} "
            f"<= bound (38) {check.bound_38:.3g}: {check.inside_38}; |e| max "
            f"{check.max_error:.3g} <= bound (41) {check.bound_41:.3g}: "
            f"{check.inside_41}"
        )
    lines.append(f"  {m.steps} steps in {m.wall_time_s:.2f} s; results in {out}/")
    _say(args, *lines)
    if args.html and html_inside is None:
        recording = _record(args, model, result, Path(args.html))
        _say(args, f"  animation: {recording.describe()}")
    elif args.html:
        # Staged, then moved with the rest of the output: describe it where it is.
        final = dataclasses.replace(recorded[0], path=out / html_inside)
        _say(args, f"  animation: {final.describe()}")
    if args.live:
        from .visualization.meshcat_live import play_live

        baseline = result.baseline.log if result.baseline is not None else None
        return _live(args, play_live, model, result.log, baseline)
    return 0


def _inside(path: str, root: Path) -> Path | None:
    """``path`` relative to ``root`` if it lies inside it, else None."""
    try:
        return Path(path).expanduser().resolve().relative_to(root.resolve())
    except ValueError:
        return None


def _record(args, model, result, path: Path):
    """The run (and its twin) as a meshcat animation at ``path``."""
    from .visualization.meshcat_recorder import record_html

    twin = result.baseline.log if result.baseline is not None else None
    return record_html(
        model, result.log, path, twin, fps=args.fps, magnify=args.magnify
    )


def cmd_paper(args) -> int:
    """``mmnn paper``: reproduce experiments A and B with every decoupler.

    Everything is written into a staging directory and moved into ``--out``
    when complete, ``summary.json`` and ``index.html`` last; an interrupted
    command leaves the previous output as it was. With more than one worker
    the cluster is started first: its workers start (and import their
    tasks' modules) while this process loads the scenarios.
    """
    from .outputs import check_output_directory
    from .studies.cluster import default_workers, study_client

    out = check_output_directory(args.out)
    start = time.perf_counter()
    workers = default_workers() if args.workers is None else args.workers
    with contextlib.ExitStack() as stack:
        client = None
        if workers > 1:  # its workers start while this process loads the scenarios
            client = stack.enter_context(
                study_client(workers, preload=PAPER_WORKER_MODULES, wait=False)
            )
        summary, figures, report = _paper(args, out, client)
    from .experiments.paper import paper_summary_markdown

    animation = report.animation
    lines = [
        paper_summary_markdown(summary),
        f"{len(figures)} figures in {out / 'figures'}/; summary in {out}/summary.md",
    ]
    if animation is not None:
        lines.append(
            f"animation: {out / animation.path.name} ({animation.size_mb:.2f} MB, "
            f"{animation.frames} frames)"
        )
    lines += [
        f"report: {out / report.index.name}",
        f"total {time.perf_counter() - start:.1f} s",
    ]
    _say(args, *lines)
    return 0


#: What ``mmnn paper``'s workers import as they start: the modules of their
#: tasks (the runs, and the figures).
PAPER_WORKER_MODULES = ("mmnn.experiments.paper", "mmnn.visualization.figures")


def _paper(args, out: Path, client):
    """``mmnn paper``'s runs, files, figures and report (see :func:`cmd_paper`).

    Returns:
        ``(summary, figures, report)``.
    """
    from .experiments import paper_summary, run_paper, write_paper
    from .experiments.paper import PAPER_CASES, PAPER_SCENARIOS
    from .outputs import OutputDirectory
    from .visualization.figures import scenario_drawings
    from .visualization.report import ANIMATION, animation_part, write_paper_report

    total = len(PAPER_SCENARIOS)
    settings = {"command": "paper", "duration": args.duration}
    with OutputDirectory(out, settings, last=("summary.json", "index.html")) as staged:
        # each run's files and each scenario's figures are written into the
        # staging directory by the worker that ran them, as they are done
        with _bar(args, total, "scenario", "mmnn paper") as bar:
            results = run_paper(
                progress=bar.runs,
                duration=args.duration,
                scenarios=PAPER_SCENARIOS,
                cases=PAPER_CASES,
                workers=1 if client is None else None,
                out_dir=staged.staging,
                after=(
                    *scenario_drawings(staged.staging),
                    partial(animation_part, staged.staging),
                ),
                client=client,
                timeseries=args.timeseries,
                keep_logs=False,
            )
        drawn = {
            key: path
            for parts in results.after.values()
            for part in parts
            for key, path in part.items()
        }
        recording = drawn.pop(ANIMATION, None)
        summary = paper_summary(results)
        write_paper(results, staged.staging, runs=False)
        report = write_paper_report(
            results, staged.staging, drawn, summary, animation=recording
        )
        figures = drawn
    return summary, figures, report


def cmd_view(args) -> int:
    """``mmnn view``: a run's results as a meshcat animation, a file or live."""
    if not args.html and not args.live:
        raise MmnnError("mmnn view needs --html FILE, --live, or both")
    if args.html:
        from .visualization.meshcat_recorder import record_result_dir

        recording = record_result_dir(
            args.result_dir,
            args.html,
            twin=args.twin,
            fps=args.fps,
            magnify=args.magnify,
            twin_layout=args.layout,
        )
        print(f"animation: {recording.describe()}")
    if args.live:
        from .visualization.meshcat_live import play_result_dir

        return _live(
            args, play_result_dir, args.result_dir, args.twin, twin_layout=args.layout
        )
    return 0


def _live(args, play, *inputs, **options) -> int:
    """``play(*inputs, ...)`` live until Ctrl-C (``--live`` of ``run`` and ``view``)."""

    def announce(viewer) -> None:
        print(f"live viewer: {viewer.url}  (open it in a browser; Ctrl-C stops)")
        print("  " + viewer.legend.replace("\n", "\n  "), flush=True)

    try:
        play(*inputs, fps=args.fps, magnify=args.magnify, ready=announce, **options)
    except KeyboardInterrupt:
        print("live viewer stopped", file=sys.stderr)
        return 130
    return 0


def cmd_sweep_frequency(args) -> int:
    """``mmnn sweep-frequency``: attenuation of the sinusoid vs its frequency."""
    from .experiments import load_scenario
    from .experiments.frequency import frequency_sweep
    from .outputs import OutputDirectory, check_output_directory
    from .visualization import plot_attenuation

    out = check_output_directory(args.out)
    scenario = load_scenario(args.scenario)
    with _bar(args, 0, "run", f"{scenario.name} frequencies") as bar:
        sweep = frequency_sweep(
            scenario,
            args.frequencies,
            args.cases,
            duration=args.duration,
            workers=args.workers,
            progress=bar.runs,
        )
    settings = {"command": "sweep-frequency", "scenario": scenario.name}
    with OutputDirectory(out, settings) as staged:
        paths = sweep.write(staged.staging)
        figure = plot_attenuation(
            sweep.frequencies,
            sweep.attenuation,
            staged.staging / "attenuation.png",
            f"{scenario.name}: disturbance rejection vs frequency",
        )
    _say(
        args,
        sweep.table(),
        f"results in {out / paths['csv'].name}, {out / paths['json'].name}; "
        f"plot {out / figure.name}",
    )
    return 0


def cmd_study(args) -> int:
    """``mmnn study``: a study file's runs on Dask, then its figures and index."""
    from .studies import load_study, study
    from .studies.index import study_index_html, write_index
    from .studies.summary import percentile_markdown, percentile_table
    from .visualization.study_figures import study_figures

    start = time.perf_counter()
    spec = load_study(args.study)
    out = Path(args.out)
    try:
        table = study(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            restart=args.restart,
            dashboard=args.dashboard,
            progress=not (args.no_progress or args.quiet),
        )
    except KeyboardInterrupt:
        print(
            f"mmnn: interrupted; the finished runs are in {out / 'results.parquet'}; "
            "run the same command again to finish",
            file=sys.stderr,
        )
        return 130
    wall = time.perf_counter() - start
    summaries = percentile_table(table, spec.decouplers)
    figures = study_figures(table, spec, out)
    page = study_index_html(spec, summaries, figures, out, table.num_rows, wall)
    index = write_index(out, page)
    _say(
        args,
        percentile_markdown(summaries),
        f"{table.num_rows} runs in {out / 'results.parquet'}; report: {index}",
        f"total {wall:.1f} s",
    )
    return 0


def cmd_compare(args) -> int:
    """``mmnn compare``: two ``mmnn paper`` directories, case by case."""
    from .experiments.compare import compare_paper_dirs

    ok, report = compare_paper_dirs(args.old, args.new, args.rtol, args.atol)
    print(report)
    return 0 if ok else 1


def cmd_scenarios(args) -> int:
    """``mmnn scenarios``: list the shipped scenarios."""
    from .experiments import load_scenario
    from .resources import scenario_dir

    for path in sorted(scenario_dir().glob("*.toml")):
        scenario = load_scenario(path)
        kind = scenario.decoupler.kind
        print(f"{scenario.name}  [decoupler: {kind}, {DECOUPLERS[kind].label}]")
        if not args.brief:
            text = " ".join(scenario.description.split())
            print(
                textwrap.fill(text, 88, initial_indent="    ", subsequent_indent="    ")
            )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mmnn``."""
    parser = argparse.ArgumentParser(
        prog="mmnn",
        description="Macro-mini manipulators with an adaptive NN decoupler.",
    )
    parser.add_argument("--version", action="version", version=f"mmnn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one scenario", formatter_class=_Formatter)
    run.add_argument("scenario", help="scenario file, or the name of a shipped one")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument(
        "--decoupler",
        choices=DECOUPLERS,
        help="run this decoupler with the scenario's table for it (default: the "
        "scenario's type; a scenario without one runs mmnn's default)",
    )
    run.add_argument("--seed", type=int, help="override the scenario's seed")
    run.add_argument(
        "--duration",
        type=_positive,
        help="override the duration [s]; the metrics window scales with it",
    )
    run.add_argument(
        "--no-baseline", action="store_true", help="skip the no-decoupler twin run"
    )
    _add_output_options(run)
    _add_animation_options(run)
    run.set_defaults(func=cmd_run)

    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's experiments A and B",
        formatter_class=_Formatter,
    )
    paper.add_argument("--out", default="results/paper", help="output directory")
    paper.add_argument(
        "--duration",
        type=_positive,
        help="shorter runs for a quick look (not the reported numbers) [s]",
    )
    paper.add_argument(
        "--workers", type=_count, help="processes (default: core count; 1: here)"
    )
    paper.add_argument(
        "--timeseries",
        action="store_true",
        help="also write every run's full time series (timeseries.npz, about 6 MB "
        "a run)",
    )
    _add_output_options(paper)
    paper.set_defaults(func=cmd_paper)

    view = sub.add_parser(
        "view",
        help="a run's results as a meshcat animation",
        formatter_class=_Formatter,
    )
    view.add_argument("result_dir", help="the --out directory of `mmnn run`")
    view.add_argument(
        "--twin", help="another run (directory or .npz) to show as the twin"
    )
    view.add_argument(
        "--layout",
        choices=("side", "ghost"),
        default="side",
        help="twin beside the run or over it",
    )
    _add_animation_options(view)
    view.set_defaults(func=cmd_view)

    freq = sub.add_parser(
        "sweep-frequency",
        help="attenuation of a sinusoidal disturbance vs frequency",
        formatter_class=_Formatter,
    )
    freq.add_argument("scenario", help="scenario with a sinusoidal disturbance")
    freq.add_argument("--out", required=True, help="output directory")
    freq.add_argument(
        "--frequencies",
        type=_positive,
        nargs="+",
        help="frequencies [Hz] (default: 12 log-spaced from 0.2 to 10)",
    )
    freq.add_argument(
        "--cases",
        nargs="+",
        default=list(DEFAULT_CASES),
        help="decoupler types (none is always run)",
    )
    freq.add_argument("--duration", type=_positive, help="override the duration [s]")
    freq.add_argument("--workers", type=_count, help="processes (default: core count)")
    _add_output_options(freq)
    freq.set_defaults(func=cmd_sweep_frequency)

    stu = sub.add_parser(
        "study", help="a grid / Monte Carlo study on Dask", formatter_class=_Formatter
    )
    stu.add_argument("study", help="study file (see docs/studies.md)")
    stu.add_argument("--out", required=True, help="results directory")
    stu.add_argument(
        "--workers", type=int, help="local worker processes (default: core count)"
    )
    stu.add_argument(
        "--scheduler", help="run on the Dask cluster at this address (tcp://HOST:PORT)"
    )
    stu.add_argument(
        "--dashboard",
        help="the local cluster's dashboard address (default: a free port on "
        "127.0.0.1)",
    )
    stu.add_argument(
        "--restart",
        action="store_true",
        help="discard the results of a different study in --out",
    )
    _add_output_options(stu)
    stu.set_defaults(func=cmd_study)

    comp = sub.add_parser(
        "compare",
        help="compare two `mmnn paper` output directories",
        formatter_class=_Formatter,
    )
    comp.add_argument("old", help="reference output directory")
    comp.add_argument("new", help="output directory to check")
    comp.add_argument(
        "--rtol",
        type=float,
        default=1e-9,
        help="largest relative difference accepted",
    )
    comp.add_argument(
        "--atol",
        type=float,
        default=0.0,
        help="absolute difference accepted on the errors besides [m]",
    )
    comp.set_defaults(func=cmd_compare)

    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.add_argument("--brief", action="store_true", help="names and decouplers only")
    scen.set_defaults(func=cmd_scenarios)
    return parser


class _Formatter(argparse.HelpFormatter):
    """Help that shows each option's default (where it has one).

    A default of None or False (an option that is off unless given) is not
    shown, nor one the help already states.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or not action.option_strings
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list) else default
        return f"{text} (default: {shown})"


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar on stderr"
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="print nothing but errors (no bar, no tables; files are written)",
    )


def _add_animation_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--html", help="write a self-contained meshcat animation to this .html file"
    )
    parser.add_argument(
        "--live",
        action="store_true",
        help="play the run in meshcat's viewer on 127.0.0.1 until Ctrl-C",
    )
    parser.add_argument(
        "--fps", type=_positive, default=30.0, help="animation frame rate [1/s]"
    )
    parser.add_argument(
        "--magnify",
        type=_positive,
        help="error magnification k of the markers (default: automatic)",
    )


def _configure_logging(quiet: bool) -> None:
    """Diagnostics (mmnn's warnings among them) on stderr, through logging."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("mmnn: %(levelname)s: %(message)s"))
    root = logging.getLogger("mmnn")
    root.handlers[:] = [handler]
    root.setLevel(logging.ERROR if quiet else logging.INFO)
    root.propagate = False
    logging.captureWarnings(True)
    warnings_logger = logging.getLogger("py.warnings")
    warnings_logger.handlers[:] = [handler]
    warnings_logger.setLevel(logging.ERROR if quiet else logging.WARNING)
    warnings_logger.propagate = False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mmnn`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _configure_logging(quiet=getattr(args, "quiet", False))
    try:
        return args.func(args)
    except MmnnError as err:
        print(f"mmnn: error: {err}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader went away (``mmnn scenarios | head``): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as err:  # the system refused: disk full, permissions, ...
        where = f" ({err.filename})" if getattr(err, "filename", None) else ""
        print(f"mmnn: error: {err.strerror or err}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # output directories are replaced as a whole on success only
        # (mmnn.outputs): an interrupted command leaves the previous files
        print(
            "mmnn: interrupted; output directories hold their previous files",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
