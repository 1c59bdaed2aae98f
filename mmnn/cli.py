"""The ``mmnn`` command line: thin wrappers around the library.

Sub-commands:

- ``mmnn run SCENARIO --out DIR``: one scenario (and its no-decoupler twin);
- ``mmnn paper --out DIR``: the paper's experiments A and B with every
  decoupler, the figures and the summary;
- ``mmnn scenarios``: the shipped scenarios.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from ._version import __version__
from .errors import MmnnError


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
    from .experiments import load_scenario, run_scenario, with_decoupler
    from .visualization import plot_run

    scenario = load_scenario(args.scenario)
    if args.decoupler is not None:
        scenario = with_decoupler(scenario, args.decoupler)
    changes = {}
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.duration is not None:
        scale = args.duration / scenario.duration
        start, stop = scenario.metrics_window
        changes.update(
            duration=args.duration, metrics_window=(start * scale, stop * scale)
        )
    if changes:
        scenario = dataclasses.replace(scenario, **changes)
    out = Path(args.out)
    result = run_scenario(
        scenario, _progress(args), baseline=not args.no_baseline, out_dir=out
    )
    baseline = result.baseline.log if result.baseline is not None else None
    plot_run(
        result.log,
        out,
        baseline=baseline,
        coupling=result.coupling,
        case=scenario.decoupler.type,
        window=scenario.metrics_window,
    )
    m = result.metrics
    print(f"{scenario.name} [{scenario.decoupler.type}]  seed {m['seed']}")
    print(
        f"  RMS error {m['rms_error_m'] * 1e3:.4f} mm, "
        f"max {m['max_error_m'] * 1e3:.4f} mm "
        f"over {m['window_s'][0]:g}-{m['window_s'][1]:g} s; macro amplitude "
        f"{m['macro_amplitude_rad']:.4g} rad"
    )
    if result.baseline is not None:
        b = result.baseline.metrics
        print(
            f"  without decoupler: RMS {b['rms_error_m'] * 1e3:.4f} mm, flange "
            f"{b['flange_peak_to_peak_m'] * 1e3:.2f} mm peak to peak  ->  "
            f"RMS(none)/RMS({scenario.decoupler.type}) = {result.reduction:.1f}"
        )
    for check in result.lyapunov:
        print(
            f"  Lyapunov ({check.axis}): |e_v| max {check.max_filtered_error:.3g} "
            f"<= bound (38) {check.bound_38:.3g}: {check.inside_38}; |e| max "
            f"{check.max_error:.3g} <= bound (41) {check.bound_41:.3g}: "
            f"{check.inside_41}"
        )
    print(f"  {m['steps']} steps in {m['wall_time_s']:.2f} s; results in {out}/")
    return 0


def cmd_paper(args) -> int:
    """``mmnn paper``: reproduce experiments A and B with every decoupler."""
    from .experiments import paper_summary, run_paper, write_paper
    from .experiments.paper import paper_summary_markdown
    from .visualization import paper_figures

    out = Path(args.out)
    start = time.perf_counter()
    results = run_paper(progress=_progress(args), duration=args.duration)
    write_paper(results, out)
    figures = paper_figures(results, out)
    summary = paper_summary(results)
    print(paper_summary_markdown(summary))
    print(f"{len(figures)} figures in {out / 'figures'}/; summary in {out}/summary.md")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


def cmd_scenarios(args) -> int:
    """``mmnn scenarios``: list the shipped scenarios."""
    from .experiments import load_scenario
    from .resources import scenario_dir

    for path in sorted(scenario_dir().glob("*.toml")):
        scenario = load_scenario(path)
        first = scenario.description.split(". ")[0]
        print(f"{scenario.name:24s} {first}")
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
    run.add_argument("--decoupler", choices=("none", "rbf", "oracle"))
    run.add_argument("--seed", type=int, help="override the scenario's seed")
    run.add_argument("--duration", type=float, help="override the duration [s]")
    run.add_argument(
        "--no-baseline", action="store_true", help="skip the no-decoupler twin run"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress lines")
    run.set_defaults(func=cmd_run)

    paper = sub.add_parser("paper", help="reproduce the paper's experiments A and B")
    paper.add_argument("--out", default="results/paper", help="output directory")
    paper.add_argument(
        "--duration",
        type=float,
        help="shorter runs for a quick look (not the reported numbers)",
    )
    paper.add_argument("--no-progress", action="store_true", help="no progress lines")
    paper.set_defaults(func=cmd_paper)

    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.set_defaults(func=cmd_scenarios)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mmnn`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except MmnnError as err:
        print(f"mmnn: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
