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
import os
import sys
import textwrap
import time
from pathlib import Path

from ._version import __version__
from .decouplers import DECOUPLERS
from .errors import MmnnError
from .experiments.frequency import DEFAULT_CASES


class _Progress:
    """Prints ``label: 40% (3.1 s)`` lines on stderr, every 10 %."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr

    def __call__(self, label: str):
        start = time.perf_counter()
        last = [-1]

        def report(step: int, total: int) -> None:
            tenth = (10 * step) // total
            if tenth != last[0]:
                last[0] = tenth
                elapsed = time.perf_counter() - start
                print(
                    f"  {label}: {10 * tenth:3d}% ({elapsed:.1f} s)", file=self.stream
                )

        return report


def _progress(args) -> _Progress | None:
    return None if args.no_progress else _Progress()


def cmd_run(args) -> int:
    """``mmnn run``: run one scenario, write metrics, time series and plots."""
    from .experiments import build_model, load_scenario, run_scenario, with_decoupler
    from .visualization import plot_run

    scenario = load_scenario(args.scenario)
    if args.decoupler is not None:
        scenario = with_decoupler(scenario, args.decoupler)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    out = Path(args.out)
    model = build_model(scenario)
    result = run_scenario(
        scenario,
        _progress(args),
        baseline=not args.no_baseline,
        out_dir=out,
        model=model,
    )
    baseline = result.baseline.log if result.baseline is not None else None
    plot_run(
        result.log,
        out,
        baseline=baseline,
        coupling=result.coupling,
        case=scenario.decoupler.kind,
        window=scenario.metrics_window,
    )
    m = result.metrics
    print(f"{scenario.name} [{scenario.decoupler.kind}]  seed {m.seed}")
    print(
        f"  RMS error {m.rms_error_m * 1e3:.4f} mm, "
        f"max {m.max_error_m * 1e3:.4f} mm "
        f"over {m.window_s[0]:g}-{m.window_s[1]:g} s; macro amplitude "
        f"{m.macro_amplitude_rad:.4g} rad"
    )
    if result.baseline is not None:
        b = result.baseline.metrics
        print(
            f"  without decoupler: RMS {b.rms_error_m * 1e3:.4f} mm, flange "
            f"{b.flange_peak_to_peak_m * 1e3:.2f} mm peak to peak  ->  "
            f"RMS(none)/RMS({scenario.decoupler.kind}) = {result.reduction:.1f}"
        )
    for check in result.lyapunov:
        print(
            f"  Lyapunov ({check.axis}): |e_v| max {check.max_filtered_error:.3g} "
            f"<= bound (38) {check.bound_38:.3g}: {check.inside_38}; |e| max "
            f"{check.max_error:.3g} <= bound (41) {check.bound_41:.3g}: "
            f"{check.inside_41}"
        )
    print(f"  {m.steps} steps in {m.wall_time_s:.2f} s; results in {out}/")
    if args.html:
        from .visualization.meshcat_recorder import record_html

        recording = record_html(
            model, result.log, args.html, baseline, fps=args.fps, magnify=args.magnify
        )
        print(f"  animation: {recording.describe()}")
    if args.live:
        from .visualization.meshcat_live import play_live

        return _live(args, play_live, model, result.log, baseline)
    return 0


def cmd_paper(args) -> int:
    """``mmnn paper``: reproduce experiments A and B with every decoupler."""
    from .experiments import paper_summary, run_paper, write_paper
    from .experiments.paper import paper_summary_markdown
    from .visualization import paper_figures

    out = Path(args.out)
    start = time.perf_counter()
    results = run_paper(
        progress=_progress(args), duration=args.duration, workers=args.workers
    )
    write_paper(results, out)
    figures = paper_figures(results, out)
    summary = paper_summary(results)
    print(paper_summary_markdown(summary))
    print(f"{len(figures)} figures in {out / 'figures'}/; summary in {out}/summary.md")
    from .visualization.report import write_paper_report

    report = write_paper_report(results, out, figures, summary)
    if report.animation is not None:
        print(f"animation: {report.animation.describe()}")
    print(f"report: {report.index}")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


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
    from .visualization import plot_attenuation

    def progress(done: int, total: int) -> None:
        print(f"  {done}/{total} runs", file=sys.stderr)

    scenario = load_scenario(args.scenario)
    sweep = frequency_sweep(
        scenario,
        args.frequencies,
        args.cases,
        duration=args.duration,
        workers=args.workers,
        progress=None if args.no_progress else progress,
    )
    out = Path(args.out)
    paths = sweep.write(out)
    figure = plot_attenuation(
        sweep.frequencies,
        sweep.attenuation,
        out / "attenuation.png",
        f"{scenario.name}: disturbance rejection vs frequency",
    )
    print(sweep.table())
    print(f"results in {paths['csv']}, {paths['json']}; plot {figure}")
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
            progress=not args.no_progress,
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
    print(percentile_markdown(summaries))
    print(f"{table.num_rows} runs in {out / 'results.parquet'}; report: {index}")
    print(f"total {wall:.1f} s")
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

    run = sub.add_parser("run", help="run one scenario")
    run.add_argument("scenario", help="scenario file, or the name of a shipped one")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument("--decoupler", choices=DECOUPLERS)
    run.add_argument("--seed", type=int, help="override the scenario's seed")
    run.add_argument("--duration", type=float, help="override the duration [s]")
    run.add_argument(
        "--no-baseline", action="store_true", help="skip the no-decoupler twin run"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress lines")
    _add_animation_options(run)
    run.set_defaults(func=cmd_run)

    paper = sub.add_parser("paper", help="reproduce the paper's experiments A and B")
    paper.add_argument("--out", default="results/paper", help="output directory")
    paper.add_argument(
        "--duration",
        type=float,
        help="shorter runs for a quick look (not the reported numbers)",
    )
    paper.add_argument(
        "--workers", type=int, help="processes (default: core count; 1: here)"
    )
    paper.add_argument("--no-progress", action="store_true", help="no progress lines")
    paper.set_defaults(func=cmd_paper)

    view = sub.add_parser("view", help="a run's results as a meshcat animation")
    view.add_argument("result_dir", help="the --out directory of `mmnn run`")
    view.add_argument(
        "--twin", help="another run (directory or .npz) to show as the twin"
    )
    view.add_argument(
        "--layout",
        choices=("side", "ghost"),
        default="side",
        help="twin beside the run or over it (default: side)",
    )
    _add_animation_options(view)
    view.set_defaults(func=cmd_view)

    freq = sub.add_parser(
        "sweep-frequency", help="attenuation of a sinusoidal disturbance vs frequency"
    )
    freq.add_argument("scenario", help="scenario with a sinusoidal disturbance")
    freq.add_argument("--out", required=True, help="output directory")
    freq.add_argument(
        "--frequencies",
        type=float,
        nargs="+",
        help="frequencies [Hz] (default: 12 log-spaced from 0.2 to 10)",
    )
    freq.add_argument(
        "--cases",
        nargs="+",
        default=list(DEFAULT_CASES),
        help="decoupler types (default: %(default)s; none is always run)",
    )
    freq.add_argument("--duration", type=float, help="override the duration [s]")
    freq.add_argument("--workers", type=int, help="processes (default: CPU count)")
    freq.add_argument("--no-progress", action="store_true", help="no progress lines")
    freq.set_defaults(func=cmd_sweep_frequency)

    stu = sub.add_parser("study", help="a grid / Monte Carlo study on Dask")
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
    stu.add_argument("--no-progress", action="store_true", help="no progress bar")
    stu.set_defaults(func=cmd_study)

    comp = sub.add_parser("compare", help="compare two `mmnn paper` output directories")
    comp.add_argument("old", help="reference output directory")
    comp.add_argument("new", help="output directory to check")
    comp.add_argument(
        "--rtol",
        type=float,
        default=1e-9,
        help="largest relative difference accepted (default: %(default)g)",
    )
    comp.add_argument(
        "--atol",
        type=float,
        default=0.0,
        help="absolute difference accepted on the errors besides, in metres "
        "(default: %(default)g)",
    )
    comp.set_defaults(func=cmd_compare)

    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.add_argument("--brief", action="store_true", help="names and decouplers only")
    scen.set_defaults(func=cmd_scenarios)
    return parser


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
        "--fps", type=float, default=30.0, help="animation frame rate (default: 30)"
    )
    parser.add_argument(
        "--magnify",
        type=float,
        help="error magnification k of the markers (default: automatic)",
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mmnn`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except MmnnError as err:
        print(f"mmnn: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # output directories are replaced as a whole on success only
        # (mmnn.outputs): an interrupted command leaves the previous files
        print(
            "mmnn: interrupted; output directories hold their previous files",
            file=sys.stderr,
        )
        return 130
    except BrokenPipeError:
        # the reader went away (``mmnn scenarios | head``): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
