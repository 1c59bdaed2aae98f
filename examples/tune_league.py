"""The league table's tuning: every decoupler gets the same budget.

For each sensor case (ideal, realistic, stress) and each tunable decoupler
(the paper's RBF, mmnn's default, DOB, TDE, ESO, the mini-model
feedforward), a grid of at most 14 settings over the decoupler's own one to
three parameters is run on experiments A and B with the tuning seed; with
the check of the chosen setting at twice its gain-like parameter, that is
at most 30 runs per decoupler and case. One setting per case is shared by A
and B.

Rule: among the settings that did not diverge and whose correction has an
RMS at most four times the true coupling's on both A and B (the effort
bound), take the one with the best geometric mean of the two reductions;
it must be stable with margin — with its gain-like parameter doubled, the
run neither diverges nor doubles its error on A or B — or the next best is
taken (and so on). mmnn's default has a second stage: its prediction
window over 8 and 12 samples around the first stage's best (4 runs more,
within the same budget). The feedforward has no gain-like parameter (it is not
in a loop): its margin check does not apply.

Seeds: the realistic and stress scenarios report seed 2 and are tuned on
seed 1; the ideal scenarios report the paper's seed 1 (B's disturbance) and
are tuned on seed 2 (A is deterministic: its tuning and report coincide).

    python examples/tune_league.py [--cases ideal realistic stress]
        [--decouplers rbf dob ...] [--out out/tune_league]

Writes ``OUT/tuning.json`` (every run, the chosen settings) and prints the
chosen settings as the scenario files' ``[decoupler.<type>]`` tables.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

from mmnn.experiments import load_scenario
from mmnn.experiments.sweep import run_sweep

#: The sensor cases: their scenarios and the tuning seed.
CASES = {
    "ideal": (("paper_a", "paper_b"), 2),
    "realistic": (("paper_a_realistic", "paper_b_realistic"), 1),
    "stress": (("paper_a_stress", "paper_b_stress"), 1),
}


def grid(**axes) -> list[dict]:
    """Every combination of the axes' values."""
    keys = list(axes)
    return [
        dict(zip(keys, values, strict=True))
        for values in itertools.product(*axes.values())
    ]


#: Per decoupler: its grid (per case where the ranges differ) and its
#: gain-like parameter (None: no loop, no margin check).
SEARCH = {
    "rbf": (
        {
            "ideal": grid(adaptation_gain=[1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, 2e5]),
            "realistic": grid(adaptation_gain=[50, 100, 200, 400, 800, 1600, 3200]),
            "stress": grid(adaptation_gain=[25, 50, 100, 200, 400, 800, 1600]),
        },
        "adaptation_gain",
    ),
    "prediction_error": (
        grid(memory=[5.0, 10.0, 20.0], filter_cutoff=[0.5, 1.0, 2.0])
        + grid(window=[10, 24]),
        "initial_covariance",
    ),
    "dob": (
        grid(
            cutoff=[5.0, 10.0, 20.0, 40.0, 80.0, 160.0], source=["end_point", "joints"]
        ),
        "cutoff",
    ),
    "tde": (
        grid(
            gain=[0.5, 1.0], cutoff=[10.0, 30.0, 100.0], source=["end_point", "joints"]
        ),
        "cutoff",
    ),
    "eso": (
        grid(
            bandwidth=[5.0, 10.0, 20.0, 40.0, 80.0, 160.0],
            source=["end_point", "joints"],
        ),
        "bandwidth",
    ),
    "feedforward": (
        [*grid(window=[8, 12, 16, 24], order=[2, 3]), {"prediction": "none"}],
        None,
    ),
}

#: A second stage, for a decoupler whose first grid leaves a parameter at
#: its default: these values of it around the first stage's best setting.
REFINE = {"prediction_error": grid(window=[8, 12])}

#: The effort bound: the correction's RMS over the true coupling's.
EFFORT_BOUND = 4.0


def changes(kind: str, setting: dict, seed: int) -> dict:
    """Dotted-path changes for one run of ``kind`` at ``setting``."""
    out = {"decoupler.type": kind, "seed": seed}
    out.update({f"decoupler.{kind}.{key}": value for key, value in setting.items()})
    return out


def doubled(kind: str, setting: dict, parameter: str) -> dict:
    """The setting with its gain-like parameter doubled (from its default)."""
    scenario = load_scenario("paper_a")
    base = scenario.decoupler.settings_of(kind)
    value = setting.get(parameter, getattr(base, parameter))
    limit = 480.0  # below the 500 Hz Nyquist frequency of a 1 kHz loop
    if parameter in ("cutoff", "bandwidth"):
        value = min(2.0 * value, limit)
    else:
        value = 2.0 * value
    return {**setting, parameter: value}


def evaluate(names, seed: int, kind: str, settings: list[dict]) -> list[dict]:
    """Run every setting on every scenario; the scores per setting."""
    per_scenario = []
    for name in names:
        scenario = load_scenario(name)
        points = [changes("none", {}, seed)] + [
            changes(kind, s, seed) for s in settings
        ]
        runs = run_sweep(scenario, points)
        base = runs[0]["rms_error_m"]
        per_scenario.append((base, runs[1:]))
    scores = []
    for i, setting in enumerate(settings):
        rows = [runs[i] for _, runs in per_scenario]
        bases = [base for base, _ in per_scenario]
        diverged = any(r.get("diverged") for r in rows)
        score = {"setting": setting, "diverged": diverged}
        if not diverged:
            reductions = [
                b / r["rms_error_m"] for b, r in zip(bases, rows, strict=True)
            ]
            efforts = [r["correction_rms_m_s2"] / r["coupling_rms_m_s2"] for r in rows]
            score.update(
                rms_error_m=[r["rms_error_m"] for r in rows],
                reductions=reductions,
                efforts=efforts,
                within_effort=all(e <= EFFORT_BOUND for e in efforts),
                score=math.sqrt(reductions[0] * reductions[1]),
            )
        scores.append(score)
    return scores


def _feasible(scores: list[dict]) -> list[dict]:
    """The scores of the settings that did not diverge and kept the effort bound."""
    return [s for s in scores if not s["diverged"] and s["within_effort"]]


def tune(case: str, kind: str) -> dict:
    """The chosen setting of ``kind`` for ``case``, with every run's scores."""
    names, seed = CASES[case]
    search, parameter = SEARCH[kind]
    settings = search[case] if isinstance(search, dict) else search
    scores = evaluate(names, seed, kind, settings)
    runs = 2 * len(settings)
    if kind in REFINE:
        best = max(_feasible(scores), key=lambda s: s["score"], default=None)
        if best is not None:
            around = [{**best["setting"], **change} for change in REFINE[kind]]
            scores += evaluate(names, seed, kind, around)
            runs += 2 * len(around)
    ranked = sorted(_feasible(scores), key=lambda s: -s["score"])
    chosen, margin = None, None
    for candidate in ranked:
        if parameter is None:
            chosen = candidate
            break
        check = evaluate(
            names, seed, kind, [doubled(kind, candidate["setting"], parameter)]
        )[0]
        runs += 2
        stable = not check["diverged"] and all(
            d <= 2.0 * c
            for d, c in zip(check["rms_error_m"], candidate["rms_error_m"], strict=True)
        )
        margin = {"doubled": check, "stable": stable}
        if stable:
            chosen = candidate
            break
        if runs + 2 > 30:
            break
    return {
        "case": case,
        "decoupler": kind,
        "scenarios": list(names),
        "seed": seed,
        "runs": runs,
        "scores": scores,
        "chosen": None if chosen is None else chosen["setting"],
        "chosen_scores": chosen,
        "margin": margin,
    }


def main() -> None:
    """Tune, print the chosen tables, write the record."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES))
    parser.add_argument("--decouplers", nargs="+", default=list(SEARCH))
    parser.add_argument("--out", default="out/tune_league")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = []
    for case in args.cases:
        for kind in args.decouplers:
            result = tune(case, kind)
            record.append(result)
            best = result["chosen_scores"]
            text = (
                "none feasible"
                if best is None
                else (
                    f"A {best['reductions'][0]:.1f}x  B {best['reductions'][1]:.1f}x  "
                    f"effort {max(best['efforts']):.2f}"
                )
            )
            print(
                f"{case:9s} {kind:17s} {result['chosen']}  {text}  "
                f"({result['runs']} runs)",
                flush=True,
            )
            path = out / "tuning.json"
            temporary = path.with_name(f".{path.name}.tmp")
            temporary.write_text(json.dumps(record, indent=2) + "\n")
            temporary.replace(path)
    print()
    for case in args.cases:
        print(f"# {case}: {', '.join(CASES[case][0])}")
        for result in record:
            if result["case"] == case and result["chosen"]:
                print(f"[decoupler.{result['decoupler']}]")
                for key, value in result["chosen"].items():
                    print(f"{key} = {json.dumps(value)}")
        print()


if __name__ == "__main__":
    main()
