"""Gain vs noise: the paper's scheme's error against its adaptation gain.

Sweeps Gamma (log-spaced, 30 ... 3e4, plus the scenario files' choices) for
the paper's RBF decoupler on experiments A and B under

- ``realistic``: 10 um noise, 2 ms latency, velocity from the low-pass
  differentiator (the ``*_realistic`` sensor);
- ``noise_only``: 10 um noise, no latency (the differentiator is still
  needed: an exact velocity cannot come from a noisy sensor);
- ``latency_only``: no noise, 2 ms latency, differentiator;
- ``estimator_only``: no noise, no latency, differentiator;
- ``ideal``: exact readings and velocity;
- ``stress``: the ``*_stress`` sensor (50 um, 5 ms, 250 Hz), and
  ``stress_no_noise`` (the same without noise), measured only (the linear
  loop does not model a sensor slower than the control rate).

Each measured curve is drawn with the linear prediction of
:class:`mmnn.analysis.IntegralLoop` at k = Gamma * mean(phi^T phi) (coupling
part from the ideal no-decoupler run, plus the noise part), and the stable
limits are compared: the phase-margin bound (:func:`lag_limited_gain`), the
discrete loop's spectral radius (:func:`stable_gain_limit`) and the sweep.

    python examples/gain_vs_noise.py [--out DIR] [--figures DIR] [--workers N]

Between the last bounded and the first unbounded gain of the coarse grid, 7
more gains are run. Writes ``DIR/results.json`` and ``gain_vs_noise.png``.
About 6 minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from mmnn.analysis import (
    IntegralLoop,
    effective_gain,
    lag_limited_gain,
    phase_margin,
    sensor_lag,
    stable_gain_limit,
)
from mmnn.controllers import assumption3_rate
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched, run_sweep
from mmnn.visualization.study_plots import plot_gain_sweep

EXPERIMENTS = {"A": "paper_a", "B": "paper_b"}
ESTIMATED = {
    "sensor.end_point.rate_hz": 1000.0,
    "sensor.end_point.velocity": "low_pass_differentiator",
}
CONDITIONS = {
    "realistic": {
        **ESTIMATED,
        "sensor.end_point.noise_m": 10e-6,
        "sensor.end_point.latency_s": 0.002,
    },
    "noise_only": {
        **ESTIMATED,
        "sensor.end_point.noise_m": 10e-6,
        "sensor.end_point.latency_s": 0.0,
    },
    "latency_only": {
        **ESTIMATED,
        "sensor.end_point.noise_m": 0.0,
        "sensor.end_point.latency_s": 0.002,
    },
    "estimator_only": {
        **ESTIMATED,
        "sensor.end_point.noise_m": 0.0,
        "sensor.end_point.latency_s": 0.0,
    },
    "ideal": {},
}
STRESS = {
    "sensor.end_point.noise_m": 50e-6,
    "sensor.end_point.latency_s": 0.005,
    "sensor.end_point.rate_hz": 250.0,
    "sensor.end_point.velocity": "low_pass_differentiator",
}
MEASURED_ONLY = {
    "stress": STRESS,
    "stress_no_noise": {**STRESS, "sensor.end_point.noise_m": 0.0},
}
#: The scenario files' choices of Gamma for the paper's scheme.
CHOICES = {"ideal": 1.0e4, "realistic": 400.0, "stress": 100.0}
GAINS = sorted({*np.geomspace(30.0, 3.0e4, 13).round(0).tolist(), 100.0, 400.0, 1e4})
STRESS_GAINS = sorted({*np.geomspace(30.0, 3.0e3, 9).round(0).tolist(), 100.0})


#: A run counts as bounded when its RMS error stays below this many times the
#: no-decoupler RMS (past the limit the loop rings at several millimetres).
BOUNDED = 2.0
#: Interior points of the refinement (geometric) between the last gain that
#: beats no decoupler and the first that does not (or, if none beats it, the
#: last bounded and the first unbounded gain) of the coarse grid.
REFINE = 7


def sweep_points() -> list[tuple[str, float | None, dict]]:
    """(condition, gain or None for no decoupler, dotted-path changes)."""
    points = []
    for name, changes in [*CONDITIONS.items(), *MEASURED_ONLY.items()]:
        points.append((name, None, {**changes, "decoupler.type": "none"}))
        for gain in STRESS_GAINS if name in MEASURED_ONLY else GAINS:
            points.append(
                (name, gain, {**changes, "decoupler.rbf.adaptation_gain": gain})
            )
    return points


def changes_of(name: str) -> dict:
    """The sensor changes of a condition."""
    return {**CONDITIONS, **MEASURED_ONLY}[name]


def bracket(gains, rms, limit) -> tuple[float | None, float | None]:
    """Last gain with RMS below ``limit`` and the first one above it after it."""
    last = None
    for gain, value in zip(gains, rms, strict=True):
        if value is None or not value < limit:
            return last, gain
        last = gain
    return last, None


def refinement(gains, rms, baseline) -> tuple[float | None, float | None]:
    """Where to refine: the working bracket, else the bounded one."""
    low, high = bracket(gains, rms, baseline)
    if low is None:
        low, high = bracket(gains, rms, BOUNDED * baseline)
    return low, high


def measured_limits(gains, rms, baseline) -> dict:
    """Where the sweep beat no decoupler, stayed bounded, and was best."""
    working = bracket(gains, rms, baseline)
    bounded = bracket(gains, rms, BOUNDED * baseline)
    finite = [(r, g) for g, r in zip(gains, rms, strict=True) if r is not None]
    return {
        "largest_working_gain": working[0],
        "first_failing_gain": working[1],
        "largest_bounded_gain": bounded[0],
        "first_unbounded_gain": bounded[1],
        "best_gain": min(finite)[1] if finite else None,
        "best_rms_m": min(finite)[0] if finite else None,
    }


def study(experiment: str, workers: int) -> dict:
    """The sweep, the prediction and the limits for one experiment."""
    scenario = patched(
        load_scenario(EXPERIMENTS[experiment]), {"decoupler.type": "rbf"}
    )
    window = scenario.metrics_window
    reference = run_scenario(scenario)  # ideal RBF at the default, and its twin
    mask = reference.log.window(*window)
    phi_t_phi = effective_gain(1.0, reference.activations[mask])
    coupling = reference.baseline.coupling
    points = sweep_points()
    results = run_sweep(scenario, [p[2] for p in points], workers=workers)
    refine = []
    for name in [*CONDITIONS, *MEASURED_ONLY]:
        rows = [
            (gain, res)
            for (cond, gain, _), res in zip(points, results, strict=True)
            if cond == name
        ]
        base = rows[0][1]["rms_error_m"]
        gains = [g for g, _ in rows[1:]]
        rms = [None if r["diverged"] else r["rms_error_m"] for _, r in rows[1:]]
        low, high = refinement(gains, rms, base)
        if low is not None and high is not None:
            for gain in np.geomspace(low, high, REFINE + 2)[1:-1].round(0):
                change = {**changes_of(name), "decoupler.rbf.adaptation_gain": gain}
                refine.append((name, float(gain), change))
    if refine:
        points += refine
        results += run_sweep(scenario, [p[2] for p in refine], workers=workers)
    q_rate = assumption3_rate(
        scenario.mini_controller.kp,
        scenario.mini_controller.kd,
        scenario.mini_controller.lam,
    )
    out = {"scenario": scenario.name, "mean_phi_t_phi": phi_t_phi, "conditions": {}}
    for name in [*CONDITIONS, *MEASURED_ONLY]:
        rows = [
            (gain, res)
            for (cond, gain, _), res in zip(points, results, strict=True)
            if cond == name
        ]
        rows = rows[:1] + sorted(rows[1:], key=lambda row: row[0])
        baseline = rows[0][1]["rms_error_m"]
        gains = [g for g, _ in rows[1:]]
        rms = [None if r["diverged"] else r["rms_error_m"] for _, r in rows[1:]]
        entry = {
            "baseline_rms_m": baseline,
            "gain": gains,
            "rms_m": rms,
            "reduction": [None if r is None else baseline / r for r in rms],
            "diverged": [bool(r["diverged"]) for _, r in rows[1:]],
            "measured": measured_limits(gains, rms, baseline),
        }
        if name in MEASURED_ONLY:
            tau = sensor_lag(scenario.dt, 5, 30.0) + 1.5 * scenario.dt  # 250 Hz hold
        else:
            sensed = patched(scenario, CONDITIONS[name])
            loop = IntegralLoop.from_scenario(sensed, 1.0)
            tau = sensor_lag(
                scenario.dt, loop.latency, loop.velocity_cutoff, loop.velocity_damping
            )
            noise = sensed.sensor.end_point.noise_m
            predicted = []
            for gain in gains:
                at = loop.with_gain(gain * phi_t_phi)
                if not at.spectral_radius() < 1.0:
                    predicted.append(None)
                    continue
                det = np.sqrt(np.mean(at.simulate(coupling)[mask] ** 2, axis=0))
                noisy = noise * at.noise_gain()
                predicted.append(float(np.sqrt(np.sum(det**2) + det.size * noisy**2)))
            entry["predicted_rms_m"] = predicted
            high = 1e9 if loop.velocity_cutoff is None else 1e6
            entry["discrete_limit_gain"] = stable_gain_limit(loop, high) / phi_t_phi
        entry["lag_s"] = tau
        if tau > 0:
            k_max, w_c = lag_limited_gain(q_rate, tau)
            entry["phase_margin_limit_gain"] = k_max / phi_t_phi
            entry["phase_margin_limit_crossover_rad_s"] = w_c
            for margin in (15.0, 30.0, 45.0):
                k_m, _ = lag_limited_gain(q_rate, tau, math.radians(margin))
                entry[f"gain_at_{margin:g}deg_margin"] = k_m / phi_t_phi
        choice = CHOICES.get(name)
        entry["choice_gain"] = choice
        if choice is not None and tau > 0:
            pm, w_c = phase_margin(choice * phi_t_phi, q_rate, tau)
            entry["choice"] = {
                "gain": choice,
                "phase_margin_deg": math.degrees(pm),
                "crossover_rad_s": w_c,
            }
        out["conditions"][name] = entry
    return out


def main(argv=None) -> None:
    """Run the sweeps; write JSON and the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/gain_vs_noise")
    parser.add_argument("--figures", help="figure directory (default: --out)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {name: study(name, args.workers) for name in EXPERIMENTS}
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    panels, baselines, markers = {}, {}, {}
    for name, res in results.items():
        title = f"experiment {name} (mean phi^T phi = {res['mean_phi_t_phi']:.2f})"
        panels[title] = {}
        baselines[title] = {}
        markers[title] = sorted(CHOICES.values())
        for cond, entry in res["conditions"].items():
            data = {
                "gain": entry["gain"],
                "rms": [np.nan if r is None else r for r in entry["rms_m"]],
            }
            if "predicted_rms_m" in entry:
                data["predicted"] = [
                    np.nan if r is None else r for r in entry["predicted_rms_m"]
                ]
            panels[title][cond] = data
            baselines[title][cond] = entry["baseline_rms_m"]
            lim = entry["measured"]
            print(
                f"{name} {cond:15s}: beats none up to {lim['largest_working_gain']}"
                f" (not at {lim['first_failing_gain']}), bounded up to "
                f"{lim['largest_bounded_gain']}, best {lim['best_gain']}; discrete "
                f"limit {entry.get('discrete_limit_gain', float('nan')):.4g}; "
                f"phase-margin limit "
                f"{entry.get('phase_margin_limit_gain', float('nan')):.4g}",
                flush=True,
            )
    plot_gain_sweep(
        panels,
        Path(args.figures or out) / "gain_vs_noise.png",
        "paper's scheme: RMS true error vs Gamma (dashed: integral-loop "
        "prediction; dotted: no decoupler; grey: the scenario files' choices)",
        baselines=baselines,
        markers=markers,
    )
    print(f"results in {out}/results.json")


if __name__ == "__main__":
    main()
