"""The ``mmnn`` command line: it parses, calls :mod:`mmnn.workflows`, prints.

Sub-commands:

- ``mmnn run SCENARIO --out DIR``: one scenario (and its no-decoupler twin);
- ``mmnn paper --out DIR``: the paper's experiments A and B with every
  decoupler, the figures and the summary;
- ``mmnn view RESULT_DIR --html FILE``: a run as a meshcat animation
  (``--live``: played in meshcat's viewer on 127.0.0.1 instead);
- ``mmnn sweep-frequency SCENARIO --out DIR``: attenuation vs frequency;
- ``mmnn study STUDY.toml --out DIR``: a grid and Monte Carlo study on Dask;
- ``mmnn compare OLD NEW``: two ``mmnn paper`` directories, case by case;
- ``mmnn cell --macro NAME --attach FRAME --interface I --out FILE.toml``: a
  complete scenario for a mini on any serial macro;
- ``mmnn tune SCENARIO [SCENARIO ...] --out DIR``: the league's tuning of
  every decoupler for any scenarios, a tuned scenario and its table;
- ``mmnn serve SCENARIO``: the scenario's robot in wall-clock time, over
  RTDE and UDP (``docs/real-loop.md``);
- ``mmnn control SCENARIO --robot HOST``: its deployed controller against
  a served robot, in its own process;
- ``mmnn scenarios``: the shipped scenarios.

A command is its parser entry and one call: a script does the same with
``mmnn.paper(...)`` and so on.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import textwrap

from . import interrupts, terminal, workflows
from ._version import __version__
from .decouplers import DECOUPLERS
from .errors import MmnnError
from .experiments.frequency import DEFAULT_CASES


def _argument(convert, accept, requirement: str):
    """An argparse type: ``convert(text)``, refused unless ``accept(value)``."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"{text!r} is not {requirement}") from err
        if not accept(value):
            raise argparse.ArgumentTypeError(f"{text} must be {requirement}")
        return value

    return parse


_positive = _argument(
    float, lambda x: math.isfinite(x) and x > 0, "a finite number > 0"
)
_count = _argument(int, lambda n: n >= 1, "an integer >= 1")
_tolerance = _argument(float, lambda x: math.isfinite(x) and x >= 0, "a number >= 0")
_priority = _argument(int, lambda n: 0 <= n <= 99, "an integer 0-99")


def _say(args, lines) -> None:
    """Print the command's result lines, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _progress(args) -> bool:
    """A bar on stderr, unless ``--no-progress`` or ``--quiet``."""
    return not (getattr(args, "no_progress", False) or getattr(args, "quiet", False))


def _given(args, *names: str) -> dict:
    """The parsed options ``names`` as keywords of the workflow they go to."""
    return {name: getattr(args, name) for name in names}


def cmd_run(args) -> int:
    """``mmnn run``: one scenario and its twin, with metrics and figures."""
    outcome = workflows.run(
        args.scenario,
        args.out,
        baseline=not args.no_baseline,
        progress=_progress(args),
        **_given(args, "decoupler", "seed", "duration", "html", "fps", "magnify"),
        engine=args.engine,
    )
    _say(args, outcome.summary_lines())
    if args.live:
        from .visualization.meshcat_live import play_live

        result = outcome.result
        twin = result.baseline.log if result.baseline is not None else None
        return _live(args, play_live, outcome.model, result.log, twin)
    return 0


def cmd_paper(args) -> int:
    """``mmnn paper``: experiments A and B with every decoupler, and the report."""
    outcome = workflows.paper(
        args.out,
        progress=_progress(args),
        **_given(args, "duration", "workers", "timeseries"),
    )
    _say(args, outcome.summary_lines(tables=args.tables))
    return 0


def cmd_view(args) -> int:
    """``mmnn view``: a run's results as a meshcat animation, a file or live."""
    options = _given(args, "twin", "layout", "fps", "magnify")
    if args.html or not args.live:
        recording = workflows.view(args.result_dir, args.html, **options)
        print(f"animation: {recording.describe()}")
    if args.live:
        return _live(args, workflows.view, args.result_dir, live=True, **options)
    return 0


def _live(args, play, *inputs, **options) -> int:
    """``play(*inputs, ...)`` live until Ctrl-C (``--live`` of ``run`` and ``view``)."""

    def announce(viewer) -> None:
        print(f"live viewer: {viewer.url}  (open it in a browser; Ctrl-C stops)")
        print("  " + viewer.legend.replace("\n", "\n  "), flush=True)

    options.setdefault("fps", args.fps)
    options.setdefault("magnify", args.magnify)
    try:
        play(*inputs, ready=announce, **options)
    except KeyboardInterrupt as err:
        print("live viewer stopped", file=sys.stderr)
        return interrupts.exit_code(err)
    return 0


def cmd_sweep_frequency(args) -> int:
    """``mmnn sweep-frequency``: attenuation of the sinusoid vs its frequency."""
    outcome = workflows.sweep_frequency(
        args.scenario,
        args.out,
        progress=_progress(args),
        **_given(args, "frequencies", "cases", "duration", "workers"),
    )
    _say(args, outcome.summary_lines())
    return 0


def cmd_study(args) -> int:
    """``mmnn study``: a study file's runs on Dask, then its figures and index."""
    outcome = workflows.study_report(
        args.study,
        args.out,
        progress=_progress(args),
        **_given(args, "workers", "scheduler", "restart", "dashboard", "force"),
    )
    _say(args, outcome.summary_lines())
    return 0


def cmd_cell(args) -> int:
    """``mmnn cell``: a complete scenario for a mini on your macro, to ``--out``."""
    names = [flag[2:] for flag, _ in _COMMANDS["cell"][2] if flag != "--quiet"]
    given = {k: v for k, v in _given(args, *names).items() if v is not None}
    _say(args, workflows.cell(**given).summary_lines())
    return 0


def cmd_tune(args) -> int:
    """``mmnn tune``: each decoupler tuned on the scenarios, the tuned scenario."""
    outcome = workflows.tune(
        args.scenarios,
        args.out,
        progress=_progress(args),
        **_given(args, "decouplers", "budget", "workers", "scheduler", "tuning_seed"),
    )
    _say(args, outcome.summary_lines())
    return 0


def cmd_serve(args) -> int:
    """``mmnn serve``: play a scenario's robot until its duration, then write."""

    def ready(robot) -> None:
        over = "UDP" if robot.macro_over_udp else f"RTDE {robot.host}:30004"
        print(
            f"serving {robot.scenario.name} ({robot.steps} steps): macro over "
            f"{over}, the rest on {robot.host}:{robot.port}/udp; waiting "
            f"{robot.connect_timeout:g} s for `mmnn control`",
            flush=True,
        )

    outcome = workflows.serve(
        args.scenario,
        args.out,
        ready=ready if not args.quiet else None,
        **_given(
            args, "host", "duration", "connect_timeout", "lockstep", "priority", "cpu"
        ),
    )
    _say(args, outcome.summary_lines())
    return 130 if outcome.ended == "interrupted" else 0


def cmd_control(args) -> int:
    """``mmnn control``: the deployed controller against a served robot."""

    def ready(loop) -> None:
        welcome = loop.welcome
        print(
            f"connected to {loop.robot}: {welcome.steps} steps of {welcome.dt:g} s; "
            "Ctrl-C stops both sides",
            flush=True,
        )

    outcome = workflows.control(
        args.scenario,
        args.robot,
        args.out,
        ready=ready if not args.quiet else None,
        **_given(args, "duration", "connect_timeout", "priority", "cpu"),
    )
    _say(args, outcome.summary_lines())
    return 130 if outcome.ended == "interrupted" else 0


def cmd_compare(args) -> int:
    """``mmnn compare``: two ``mmnn paper`` directories, case by case."""
    from .experiments.compare import compare_paper_dirs

    ok, report = compare_paper_dirs(args.old, args.new, args.rtol, args.atol)
    print(report)
    return 0 if ok else 1


def cmd_scenarios(args) -> int:
    """``mmnn scenarios``: list the shipped scenarios."""
    from .experiments import shipped_scenarios

    for scenario in shipped_scenarios():
        kind = scenario.decoupler.kind
        print(f"{scenario.name}  [decoupler: {kind}, {DECOUPLERS[kind].label}]")
        if not args.brief:
            text = " ".join(scenario.description.split())
            print(
                textwrap.fill(text, 88, initial_indent="    ", subsequent_indent="    ")
            )
    return 0


class _Formatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless None, False or stated."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text, default = action.help or "", action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or not action.option_strings
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list) else default
        return f"{text} (default: {shown})"


#: Each command's options: ``(flags, keywords)``; the groups below are shared.
# fmt: off
_OUTPUT = [
    ("--no-progress", {"action": "store_true", "help": "no progress bar on stderr"}),
    ("--quiet", {"action": "store_true", "help": "print nothing but errors (no bar, "
                 "no tables; files are written)"}),
]
_SCHEDULING = [
    ("--priority", {"type": _priority, "help": "the loop's real-time (SCHED_FIFO) "
                    "priority, 1-99; 0: the normal scheduler (default 50; where "
                    "refused, the run goes on without and says so)"}),
    ("--cpu", {"type": int, "help": "pin the loop to this processor (default: "
               "none; e.g. the robot on 0, the controller on 1)"}),
]
_ANIMATION = [
    ("--html", {"help": "write a self-contained meshcat animation to this .html file"}),
    ("--live", {"action": "store_true",
                "help": "play the run in meshcat's viewer on 127.0.0.1 until Ctrl-C"}),
    ("--fps", {"type": _positive, "default": 30.0,
               "help": "animation frame rate [1/s]"}),
    ("--magnify", {"type": _positive, "help": "error magnification k of the markers "
                   "(default: automatic)"}),
]
_COMMANDS = {
    "run": (cmd_run, "run one scenario", [
        ("scenario", {"help": "scenario file, or the name of a shipped one"}),
        ("--out", {"help": "output directory (default: results/run/<scenario>)"}),
        ("--decoupler", {"choices": DECOUPLERS, "help": "run this decoupler with the "
                         "scenario's table for it (default: the scenario's type; a "
                         "scenario without one runs mmnn's default)"}),
        ("--seed", {"type": int, "help": "override the scenario's seed"}),
        ("--duration", {"type": _positive, "help": "override the duration [s]; the "
                        "metrics window scales with it"}),
        ("--no-baseline", {"action": "store_true",
                           "help": "skip the no-decoupler twin run"}),
        ("--engine", {"choices": ("pinocchio", "mujoco"), "help": "what integrates "
                      "the true arm (default: the scenario's [plant] engine)"}),
        *_OUTPUT, *_ANIMATION,
    ]),
    "paper": (cmd_paper, "reproduce the paper's experiments A and B", [
        ("--out", {"help": "output directory (default: results/paper)"}),
        ("--duration", {"type": _positive, "help": "shorter runs for a quick look "
                        "(not the reported numbers) [s]"}),
        ("--tables", {"action": "store_true", "help": "print every table of "
                      "summary.md (default: the realistic headline)"}),
        ("--workers", {"type": _count,
                       "help": "processes (default: core count; 1: here)"}),
        ("--timeseries", {"action": "store_true", "help": "also write every run's "
                          "full time series (timeseries.npz, about 6 MB a run)"}),
        *_OUTPUT,
    ]),
    "view": (cmd_view, "a run's results as a meshcat animation", [
        ("result_dir", {"help": "the --out directory of `mmnn run`"}),
        ("--twin", {"help": "another run (directory or .npz) to show as the twin"}),
        ("--layout", {"choices": ("side", "ghost"), "default": "side",
                      "help": "twin beside the run or over it"}),
        *_ANIMATION,
    ]),
    "sweep-frequency": (
        cmd_sweep_frequency, "attenuation of a sinusoidal disturbance vs frequency", [
        ("scenario", {"help": "scenario with a sinusoidal disturbance"}),
        ("--out", {"help": "output directory (default: "
                   "results/sweep-frequency/<scenario>)"}),
        ("--frequencies", {"type": _positive, "nargs": "+", "help": "frequencies "
                           "[Hz] (default: 12 log-spaced from 0.3 to 10)"}),
        ("--cases", {"nargs": "+", "default": list(DEFAULT_CASES),
                     "help": "decoupler types (none is always run)"}),
        ("--duration", {"type": _positive, "help": "override the duration [s]"}),
        ("--workers", {"type": _count, "help": "processes (default: core count)"}),
        *_OUTPUT,
    ]),
    "study": (cmd_study, "a grid / Monte Carlo study on Dask", [
        ("study", {"help": "study file (see docs/studies.md)"}),
        ("--out", {"help": "results directory (default: results/study/<study>)"}),
        ("--workers", {"type": int,
                       "help": "local worker processes (default: core count)"}),
        ("--scheduler", {"help": "run on the Dask cluster at this address "
                         "(tcp://HOST:PORT)"}),
        ("--dashboard", {"help": "the local cluster's dashboard address (default: "
                         "a free port on 127.0.0.1)"}),
        ("--restart", {"action": "store_true",
                       "help": "discard the results of a different study in --out"}),
        ("--force", {"action": "store_true", "help": "run a study larger than the "
                     "limits of mmnn.studies.limits (runs, time, disk)"}),
        *_OUTPUT,
    ]),
    "compare": (cmd_compare, "compare two `mmnn paper` output directories", [
        ("old", {"help": "reference output directory"}),
        ("new", {"help": "output directory to check"}),
        ("--rtol", {"type": _tolerance, "default": 1e-9,
                    "help": "largest relative difference accepted"}),
        ("--atol", {"type": _tolerance, "default": 0.0, "help": "absolute "
                    "difference accepted on the errors besides [m]"}),
    ]),
    "cell": (cmd_cell, "write a complete scenario for a mini on your macro", [
        ("--macro", {"required": True, "help": "example-robot-data name or URDF"}),
        ("--attach", {"required": True, "help": "the macro link carrying the mini"}),
        ("--mini", {"help": "the mini's URDF (default: mini_spatial_3dof.urdf)"}),
        ("--interface", {"required": True, "help": "the macro's joint path",
                         "choices": ("fci", "rtde-e", "rtde-cb3", "ideal")}),
        ("--disturbance", {"choices": ("sine", "random"), "help": "(default: sine)"}),
        ("--frequency", {"type": _positive, "help": "the sine's, or the noise's "
                         "cut-off [Hz] (default: 1, 5)"}),
        ("--amplitude", {"type": _positive, "help": "on each joint (a sine's, the "
                         "noise's RMS) [N m] (default: for 10 mm at the flange)"}),
        ("--joints", {"nargs": "+", "help": "the macro joints shaken (default: the "
                      "two that move the flange most)"}),
        ("--q0", {"type": float, "nargs": "+", "help": "the macro's angles, or all "
                  "[rad] (default: searched away from singularities)"}),
        ("--seed", {"type": int, "help": "the scenario's seed (default: 1)"}),
        ("--bandwidth", {"type": _positive, "help": "macro PD [Hz] (default: 8)"}),
        ("--damping", {"type": _positive, "help": "its damping ratio (default: 0.7)"}),
        ("--out", {"required": True, "help": "the scenario file to write (.toml)"}),
        _OUTPUT[1],
    ]),
    "tune": (cmd_tune, "tune every decoupler on scenarios (the league's rule)", [
        ("scenarios", {"nargs": "+", "help": "scenario files or shipped names; "
                       "several share one setting (geometric mean)"}),
        ("--out", {"required": True, "help": "output directory (tuned.toml, "
                   "tuning.json, tuning.md)"}),
        ("--budget", {"type": int, "default": 30, "help": "runs per decoupler per "
                      "scenario (grid, refinement, margin checks)"}),
        ("--decouplers", {"nargs": "+", "help": "the types to tune (default: rbf "
                          "prediction_error dob tde eso feedforward)"}),
        ("--workers", {"type": int,
                       "help": "local worker processes (default: core count)"}),
        ("--scheduler", {"help": "run on the Dask cluster at this address "
                         "(tcp://HOST:PORT)"}),
        ("--tuning-seed", {"type": int, "help": "the tuning runs' seed (default: "
                           "each scenario's seed + 1, reported on its own)"}),
        *_OUTPUT,
    ]),
    "serve": (cmd_serve, "play a scenario's robot in wall-clock time", [
        ("scenario", {"help": "scenario file, or the name of a shipped one"}),
        ("--host", {"default": "127.0.0.1", "help": "address to serve on (any "
                    "loopback address: several robots at once)"}),
        ("--duration", {"type": _positive, "help": "run time [s] (default: the "
                        "scenario's)"}),
        ("--out", {"help": "output directory (default: results/serve/<scenario>)"}),
        ("--connect-timeout", {"type": _positive, "default": 30.0,
                               "help": "how long to wait for the controller [s]"}),
        ("--lockstep", {"action": "store_true", "help": "no wall clock: each step "
                        "waits for its command (checks the link against the "
                        "simulation with actuation_delay_steps = 1)"}),
        *_SCHEDULING,
        _OUTPUT[1],
    ]),
    "control": (cmd_control, "run a scenario's controller against a served robot", [
        ("scenario", {"help": "the robot's scenario (file or shipped name)"}),
        ("--robot", {"required": True, "help": "the robot's address"}),
        ("--duration", {"type": _positive, "help": "stop after this run time [s] "
                        "(default: when the robot stops)"}),
        ("--out", {"help": "output directory (default: results/control/<scenario>)"}),
        ("--connect-timeout", {"type": _positive, "default": 30.0,
                               "help": "how long to wait for the robot [s]"}),
        *_SCHEDULING,
        _OUTPUT[1],
    ]),
    "scenarios": (cmd_scenarios, "list the shipped scenarios", [
        ("--brief", {"action": "store_true", "help": "names and decouplers only"}),
    ]),
}
# fmt: on


class _Parser(argparse.ArgumentParser):
    """A usage error is one line, ``mmnn: error: ...`` (``-h`` shows the usage)."""

    def error(self, message: str):
        """Print the one line and exit 2."""
        command = self.prog.removeprefix("mmnn").strip()
        where = f"{command}: " if command else ""
        self.exit(2, f"mmnn: error: {where}{message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mmnn``."""
    parser = _Parser(
        prog="mmnn",
        description="Macro-mini manipulators with an adaptive NN decoupler.",
    )
    parser.add_argument("--version", action="version", version=f"mmnn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (func, text, options) in _COMMANDS.items():
        command = sub.add_parser(name, help=text, formatter_class=_Formatter)
        for flag, keywords in options:
            command.add_argument(flag, **keywords)
        command.set_defaults(func=func)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mmnn`` command."""
    args = build_parser().parse_args(argv)
    interrupts.reset()
    try:
        # diagnostics on stderr, one line per kind; SIGTERM unwinds as Ctrl-C
        with (
            terminal.command_output(quiet=getattr(args, "quiet", False)),
            interrupts.terminate_as_interrupt(),
        ):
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
    except KeyboardInterrupt as err:  # what the files hold: mmnn.interrupts
        print(interrupts.message(err), file=sys.stderr)
        return interrupts.exit_code(err)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
