"""A suite of generated cells: ``mmnn cell`` on many arms, every decoupler on each.

Each cell of :data:`CELLS` is written by :func:`mmnn.cell` (a mini on an
example-robot-data arm, a vendor's joint interface, a realistic end-point,
a posture searched or given, the shaking sized to move the flange 10 mm
peak to peak) and run, as a study on the Dask engine (:func:`mmnn.study`,
one local cluster for all), with the decouplers of :data:`DECOUPLERS` that
the cell can build, over its scenario's metrics window (the second half of
the run). The output directory holds:

- ``scenarios/<cell>.toml``: the cells' scenarios, as ``mmnn cell`` wrote
  them (run one with ``mmnn run``);
- ``scenarios/<cell>_rbf.toml``: the same with the spans the paper's RBF
  needs (:data:`RBF_TABLE`);
- ``studies/<cell>/``, ``studies/<cell>_rbf/``: each cell's studies (their
  files, ``results.parquet``);
- ``cells.parquet``: one row per (cell, decoupler): the cell's arm,
  interface, shaking, seed, the run's RMS error [m], its reduction
  RMS(none) / RMS, whether and when it diverged;
- ``cells.md``: per cell, the RMS with no decoupler [um], each decoupler's
  reduction, and the default's share of the floor in decibels,
  f = log(reduction of prediction_error) / log(reduction of the floor).

Every file is written atomically; every seed is in the scenarios and the
table. The default decoupler (``prediction_error``) is whatever mmnn ships.
A rerun into the same DIR keeps the scenarios the same request wrote and
the studies that finished (the study engine resumes): it runs what is
missing.

    python benchmarks/cells.py --out DIR [--workers 2] [--quick] [--tune]

``--quick`` runs three cells for 2 s (a smoke test); the suite is 13 cells
of 10 s. ``--tune`` adds the default tuned on each cell by ``mmnn tune``
(``tuned/<cell>/``, a column and its f; about 25 more runs per cell).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

import mmnn
from mmnn.experiments import (
    build_experiment,
    build_model,
    load_scenario,
    with_decoupler,
)
from mmnn.experiments.cell import CellRequest
from mmnn.outputs import write_text_atomic
from mmnn.studies.errors import StudyError

#: The decouplers each cell runs, if it can build them (none first, then the
#: default, the alternatives, and the sensor-limited floor).
DECOUPLERS = ("none", "prediction_error", "feedforward", "dob", "tde", "eso", "rbf")
FLOOR = "floor"
DEFAULT = "prediction_error"
#: The default tuned by ``mmnn tune`` on the cell (its own budget, a tuning
#: seed other than the reporting one), with ``--tune``.
TUNED = "prediction_error tuned"
#: The paper's RBF needs its inputs' spans declared per arm: the suite gives
#: it those of the shipped spatial scenarios (``ur5_spatial_sinusoid``),
#: untuned, in a scenario of its own that extends the cell's (the other
#: decouplers never see them).
RBF_TABLE = """
[decoupler]
inputs = ["q[macro]", "v[macro]"]
spans = { "q[macro]" = 0.1, "v[macro]" = 0.5 }
"""


@dataclass(frozen=True)
class Cell:
    """One cell of the suite: the arguments of :func:`mmnn.cell`.

    Attributes:
        name: the cell's (and its scenario's) name.
        macro: the example-robot-data arm.
        attach: the link carrying the mini.
        interface: the macro's joint path (``fci``, ``rtde-e``, ...).
        disturbance: ``"sine"`` or ``"random"`` (filtered noise).
        frequency: the sine's frequency or the noise's cut-off [Hz].
        q0: the macro's angles [rad]; None: searched by ``mmnn cell``.
        seed: the scenario's seed (noise of the sensors and the shaking).
    """

    name: str
    macro: str
    attach: str
    interface: str
    disturbance: str
    frequency: float
    q0: tuple[float, ...] | None = None
    seed: int = 1


#: The suite: 9 arms (two with continuous joints: kinova, bravo7), four
#: interfaces, sines and filtered noise, searched and given postures.
CELLS = (
    Cell("panda_fci_sine2", "panda", "panda_link8", "fci", "sine", 2.0, seed=11),
    Cell("ur10_rtde_noise5", "ur10", "tool0", "rtde-e", "random", 5.0, seed=12),
    Cell("ur5_fci_noise5", "ur5", "tool0", "fci", "random", 5.0, seed=13),
    Cell("ur3_rtde_sine1.2", "ur3", "tool0", "rtde-e", "sine", 1.2, seed=14),
    Cell(
        "kinova_rtde_sine1",
        "kinova",
        "j2s6s200_end_effector",
        "rtde-e",
        "sine",
        1.0,
        seed=15,
    ),
    Cell("z1_rtde_noise5", "z1", "link06", "rtde-e", "random", 5.0, seed=16),
    Cell("xarm7_fci_sine1.5", "xarm7", "link_eef", "fci", "sine", 1.5, seed=17),
    Cell(
        "ur5_cb3_sine1_posed",
        "ur5",
        "tool0",
        "rtde-cb3",
        "sine",
        1.0,
        q0=(0.0, -1.2, 1.6, -1.9, -1.57, 0.0),
        seed=18,
    ),
    Cell(
        "panda_ideal_noise3_posed",
        "panda",
        "panda_link8",
        "ideal",
        "random",
        3.0,
        q0=(0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8),
        seed=19,
    ),
    Cell(
        "bravo7_rtde_sine1",
        "bravo7_no_ee",
        "end_effector_ball",
        "rtde-e",
        "sine",
        1.0,
        seed=20,
    ),
    Cell(
        "so101_rtde_sine1",
        "so101",
        "gripper_frame_link",
        "rtde-e",
        "sine",
        1.0,
        seed=21,
    ),
    Cell(
        "ur10_fci_sine2_posed",
        "ur10",
        "tool0",
        "fci",
        "sine",
        2.0,
        q0=(0.5, -1.0, 1.3, -1.8, -1.57, 0.3),
        seed=22,
    ),
    Cell(
        "kinova_fci_noise4",
        "kinova",
        "j2s6s200_end_effector",
        "fci",
        "random",
        4.0,
        seed=23,
    ),
)
#: ``--quick``: a Panda, a continuous-joint Kinova, a slow-interface UR3.
QUICK = ("panda_fci_sine2", "kinova_rtde_sine1", "ur3_rtde_sine1.2")


def write_cells(cells, out: Path, duration: float) -> dict[str, Path]:
    """Each cell's scenario, by :func:`mmnn.cell`; ``{name: path}``."""
    paths = {}
    for cell in cells:
        path = out / "scenarios" / f"{cell.name}.toml"
        paths[cell.name] = path
        if _written_by(path, cell, duration):
            print(f"{cell.name}: kept {path}", flush=True)
            continue
        start = time.perf_counter()
        outcome = mmnn.cell(
            cell.macro,
            cell.attach,
            path,
            interface=cell.interface,
            disturbance=cell.disturbance,
            frequency=cell.frequency,
            q0=cell.q0,
            seed=cell.seed,
            duration=duration,
        )
        print(
            f"{cell.name}: {outcome.amplitude:.4g} N m on {', '.join(outcome.joints)}"
            f" ({time.perf_counter() - start:.1f} s)",
            flush=True,
        )
    return paths


def _request(cell: Cell, duration: float) -> CellRequest:
    return CellRequest(
        cell.macro,
        cell.attach,
        cell.interface,
        disturbance=cell.disturbance,
        frequency=cell.frequency,
        q0=cell.q0,
        seed=cell.seed,
        duration=duration,
    )


def _written_by(path: Path, cell: Cell, duration: float) -> bool:
    """Whether ``path`` is the scenario the same ``mmnn cell`` request wrote.

    Its ``[notes] generated_by`` and its duration: a rerun keeps it (delete
    ``DIR/scenarios`` to design the cells again).
    """
    if not path.is_file():
        return False
    try:
        scenario = load_scenario(path)
    except mmnn.MmnnError:
        return False
    command = _request(cell, duration).command_line(path)
    return scenario.notes.get("generated_by") == command and math.isclose(
        scenario.duration, duration
    )


def rbf_scenario(path: Path) -> Path:
    """The cell's scenario with :data:`RBF_TABLE`, beside it (``<cell>_rbf.toml``)."""
    rbf = path.with_name(f"{path.stem}_rbf.toml")
    text = f'extends = "{path.name}"\nname = "{path.stem}_rbf"\n{RBF_TABLE}'
    write_text_atomic(rbf, text)
    return rbf


def buildable(scenario_path: Path, kinds) -> tuple[list[str], dict[str, str]]:
    """The decouplers of ``kinds`` the cell can build; why the others cannot."""
    scenario = load_scenario(scenario_path)
    model = build_model(scenario)
    kept, refused = [], {}
    for kind in kinds:
        try:
            build_experiment(with_decoupler(scenario, kind), model)
        except mmnn.MmnnError as err:
            refused[kind] = str(err)
            continue
        kept.append(kind)
    return kept, refused


def study_text(scenario_path: Path, decouplers: list[str]) -> str:
    """A study of one point: the cell's scenario with each decoupler."""
    listed = ", ".join(f'"{d}"' for d in decouplers)
    return f'scenario = "{scenario_path.resolve()}"\ndecouplers = [{listed}]\n'


def run_cells(
    paths: dict[str, Path], cells, out: Path, scheduler: str, tuned: bool = False
) -> list[dict]:
    """Each cell's study on the cluster at ``scheduler``; the table's rows.

    With ``tuned``, also the default tuned on each cell (:func:`tuned_row`).
    """
    rows = []
    for cell in cells:
        path = paths[cell.name]
        others = [k for k in (*DECOUPLERS, FLOOR) if k != "rbf"]
        kinds, refused = buildable(path, others)
        rbf_path = rbf_scenario(path)
        rbf_kinds, rbf_refused = buildable(rbf_path, ["rbf"])
        refused.update(rbf_refused)
        for kind, reason in refused.items():
            print(f"{cell.name}: {kind} not run: {reason}", flush=True)
        results = _study(path, kinds, out / "studies" / cell.name, scheduler)
        if rbf_kinds:
            directory = out / "studies" / rbf_path.stem
            results += _study(rbf_path, rbf_kinds, directory, scheduler)
        head = _identity(cell, load_scenario(path))
        nones = [r for r in results if r["decoupler"] == "none"]
        none_rms = (
            nones[0]["rms_error_m"] if nones and not nones[0]["diverged"] else None
        )
        for row in results:
            if row["decoupler"] == "rbf" and not row["diverged"] and none_rms:
                row["reduction_factor"] = none_rms / row["rms_error_m"]
            rows.append(
                {
                    **head,
                    "seed": int(row["seed"]),
                    "decoupler": row["decoupler"],
                    "rms_error_m": row.get("rms_error_m"),
                    "reduction": row.get("reduction_factor"),
                    "diverged": bool(row["diverged"]),
                    "diverged_t_s": row.get("diverged_t_s"),
                }
            )
        for kind in refused:
            rows.append(
                {
                    **head,
                    "seed": cell.seed,
                    "decoupler": kind,
                    "rms_error_m": None,
                    "reduction": None,
                    "diverged": False,
                    "diverged_t_s": None,
                }
            )
        if tuned:
            rows.append(
                {**head, **tuned_row(path, out / "tuned" / cell.name, scheduler)}
            )
        print(f"{cell.name}: {len(results)} runs", flush=True)
    return rows


def tuned_row(scenario_path: Path, directory: Path, scheduler: str) -> dict:
    """The default tuned on one cell by ``mmnn tune`` (:func:`mmnn.tune`).

    Its own budget (30 runs), tuned on the cell's seed + 1 and reported on
    the cell's seed, as the league. A finished tuning of the same file in
    ``directory`` is read, not run again.
    """
    record = directory / "tuning.json"
    tuning = json.loads(record.read_text()) if record.exists() else None
    if tuning is None or tuning["scenarios"][0]["source"] != str(scenario_path):
        mmnn.tune(scenario_path, directory, decouplers=[DEFAULT], scheduler=scheduler)
        tuning = json.loads(record.read_text())
    report = tuning["report"][0]
    run = report["runs"][DEFAULT]["tuned"]
    diverged = bool(run.get("diverged"))
    return {
        "seed": int(report["seed"]),
        "decoupler": TUNED,
        "rms_error_m": None if diverged else run.get("rms_error_m"),
        "reduction": run.get("reduction"),
        "diverged": diverged,
        "diverged_t_s": run.get("diverged_t_s") if diverged else None,
    }


def _study(scenario_path: Path, kinds, directory: Path, scheduler: str) -> list:
    """The rows of one point of ``scenario_path`` per decoupler (:func:`mmnn.study`).

    A finished study of the same file in ``directory`` is read, not run
    again (the study engine resumes); a different one there is replaced.
    """
    directory.mkdir(parents=True, exist_ok=True)
    study_file = directory / "study.toml"
    write_text_atomic(study_file, study_text(scenario_path, kinds))
    try:
        table = mmnn.study(study_file, directory, scheduler=scheduler, progress=False)
    except StudyError:  # another study's results: discarded
        table = mmnn.study(
            study_file, directory, scheduler=scheduler, restart=True, progress=False
        )
    return table.to_pylist()


def _identity(cell: Cell, scenario) -> dict:
    """The columns of a cell's rows that name the cell."""
    return {
        "cell": cell.name,
        "macro": cell.macro,
        "interface": cell.interface,
        "disturbance": cell.disturbance,
        "frequency_hz": cell.frequency,
        "posture": "given" if cell.q0 else "searched",
        "duration_s": scenario.duration,
        "window_start_s": scenario.metrics_window[0],
        "window_stop_s": scenario.metrics_window[1],
    }


def share_of_floor(default: float | None, floor: float | None) -> float | None:
    """The default's share of the floor: log(its reduction) / log(the floor's)."""
    if not default or not floor or floor <= 1.0 or default <= 0.0:
        return None
    return math.log(default) / math.log(floor)


def markdown(rows: list[dict]) -> str:
    """The table: none's RMS, each decoupler's reduction, the default's f."""
    tuned = any(r["decoupler"] == TUNED for r in rows)
    kinds = [DEFAULT, *([TUNED] if tuned else []), *DECOUPLERS[2:], FLOOR]
    head = ["cell", "interface", "seed", "none RMS [um]", *kinds, "f (default)"]
    head += ["f (tuned)"] if tuned else []
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    shares, tuned_shares = [], []
    for name in cells:
        by = {r["decoupler"]: r for r in rows if r["cell"] == name}
        none = by.get("none")
        rms = none["rms_error_m"] if none and not none["diverged"] else None
        entries = [_reduction(by.get(kind)) for kind in kinds]
        f = share_of_floor(_value(by.get(DEFAULT)), _value(by.get(FLOOR)))
        if f is not None:
            shares.append(f)
        f_tuned = share_of_floor(_value(by.get(TUNED)), _value(by.get(FLOOR)))
        if f_tuned is not None:
            tuned_shares.append(f_tuned)
        extra = ["n/a" if f_tuned is None else f"{f_tuned:.2f}"] if tuned else []
        lines.append(
            "| "
            + " | ".join(
                [
                    name,
                    by[next(iter(by))]["interface"],
                    str(by[next(iter(by))]["seed"]),
                    "diverged" if rms is None else f"{rms * 1e6:.4g}",
                    *entries,
                    "n/a" if f is None else f"{f:.2f}",
                    *extra,
                ]
            )
            + " |"
        )
    for label, values in (("the default", shares), ("the tuned default", tuned_shares)):
        if values:
            lines += [
                "",
                f"f of {label} over {len(values)} cells: min {min(values):.2f}, "
                f"median {statistics.median(values):.2f}.",
            ]
    lines += [
        "",
        "Reduction = RMS(none) / RMS over the scenario's metrics window (x); "
        "`div` a run that diverged, `n/a` a decoupler the cell cannot build. "
        "f = log(reduction of prediction_error) / log(reduction of the floor); "
        "rbf with the spans of ur5_spatial_sinusoid (RBF_TABLE)"
        + (
            "; tuned: `mmnn tune` on the cell (30 runs, tuned on seed + 1)."
            if tuned
            else "."
        ),
    ]
    return "\n".join(lines) + "\n"


def _value(row: dict | None) -> float | None:
    if row is None or row["diverged"] or row["reduction"] is None:
        return None
    return float(row["reduction"])


def _reduction(row: dict | None) -> str:
    if row is None or (row["reduction"] is None and not row["diverged"]):
        return "n/a"
    if row["diverged"]:
        t = row.get("diverged_t_s")
        return "div" if t is None else f"div ({t:.3g} s)"
    return f"{row['reduction']:.3g}x"


def write_parquet_atomic(table: pa.Table, path: Path) -> None:
    """Write ``table`` to ``path`` complete or not at all (temporary, renamed)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}")
    pq.write_table(table, temporary)
    os.replace(temporary, path)


def main(argv=None) -> int:
    """Write the cells, run them, write ``cells.parquet`` and ``cells.md``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--workers", type=int, default=2, help="Dask workers")
    parser.add_argument("--quick", action="store_true", help="3 cells of 2 s")
    parser.add_argument("--duration", type=float, help="run length [s] (10; quick 2)")
    parser.add_argument(
        "--tune", action="store_true", help="also the default tuned on each cell"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cells = [c for c in CELLS if c.name in QUICK] if args.quick else list(CELLS)
    duration = args.duration or (2.0 if args.quick else 10.0)
    from mmnn.studies.cluster import local_cluster

    start = time.perf_counter()
    paths = write_cells(cells, out, duration)
    with local_cluster(args.workers) as cluster:
        rows = run_cells(paths, cells, out, cluster.scheduler_address, args.tune)
    write_parquet_atomic(pa.Table.from_pylist(rows), out / "cells.parquet")
    text = markdown(rows)
    write_text_atomic(out / "cells.md", text)
    print(text)
    print(f"{len(rows)} rows in {time.perf_counter() - start:.0f} s; {out}/cells.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
