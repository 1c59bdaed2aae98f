"""What the paper's network learns: ablation against integral action.

On experiments A and B (ideal sensors, then the realistic sensor), compares

- the paper's RBF network (default 3x3 grid on the macro's q and v);
- a single wide unit (phi = 1, an adaptive bias) at the same effective gain
  k = Gamma * mean(phi^T phi), measured over the RBF run's metrics window,
  with sigma = 0 and with the RBF's sigma;
- the linear prediction of a pure integral loop of gain k
  (:class:`mmnn.analysis.IntegralLoop`), driven by the no-decoupler run's
  true coupling;
- mmnn's default prediction-error decoupler, for reference;

and how much of the coupling any weights of the paper's network could
represent (least squares of the true coupling on the recorded activations).
Then a learning curve: RMS true error per 2 s window over 60 s runs.

    python examples/what_the_network_learns.py [--out DIR] [--figures DIR]

Writes ``DIR/results.json`` and ``learning_curves.png`` (into ``--figures``,
by default DIR). About 4 minutes on one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np

from mmnn.analysis import IntegralLoop, effective_gain, integral_attenuation
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.visualization.study_plots import plot_learning_curves

EXPERIMENTS = {"A": "paper_a", "B": "paper_b"}
SENSORS = {"ideal": "", "realistic": "_realistic"}
#: One Gaussian at the centre of the box with a width dwarfing it: phi = 1.
SINGLE_UNIT = {
    "decoupler.type": "rbf",
    "decoupler.rbf.centers": "grid",
    "decoupler.rbf.grid": [1, 1],
    "decoupler.rbf.width": 1.0e3,
}
WINDOW = (10.0, 20.0)  # ablation metrics window [s], 20 s runs
LONG = 60.0  # learning-curve run length [s]
BIN = 2.0  # learning-curve window [s]


def scenario_for(experiment: str, sensor: str, duration: float, window):
    """The shipped scenario with the given run length and metrics window."""
    base = load_scenario(EXPERIMENTS[experiment] + SENSORS[sensor])
    return dataclasses.replace(base, duration=duration, metrics_window=tuple(window))


def run(scenario, changes: dict):
    """One run without its baseline twin."""
    return run_scenario(patched(scenario, changes), baseline=False)


def rms_axes(error: np.ndarray) -> list[float]:
    """RMS per task axis [m]."""
    return np.sqrt(np.mean(error**2, axis=0)).tolist()


def rms_norm(error: np.ndarray) -> float:
    """RMS of the error norm [m]."""
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))


def explained(target: np.ndarray, regressor: np.ndarray) -> list[float]:
    """Fraction of each column's mean square that least squares explains."""
    weights, *_ = np.linalg.lstsq(regressor, target, rcond=None)
    residual = target - regressor @ weights
    return (1.0 - np.sum(residual**2, axis=0) / np.sum(target**2, axis=0)).tolist()


def predicted(loop: IntegralLoop, coupling, mask, noise_std: float) -> dict:
    """The linear loop's RMS error over ``mask``: coupling part, noise part."""
    det = loop.simulate(coupling)[mask]
    noise = noise_std * loop.noise_gain() if noise_std > 0 else 0.0
    per_axis = [float(np.hypot(d, noise)) for d in rms_axes(det)]
    return {
        "rms_error_m": float(np.sqrt(np.sum(np.square(per_axis)))),
        "rms_error_axis_m": per_axis,
        "coupling_part_m": rms_norm(det),
        "noise_part_per_axis_m": float(noise),
    }


def ablation(experiment: str, sensor: str) -> dict:
    """Every case of the ablation for one experiment and sensor (20 s runs)."""
    scenario = scenario_for(experiment, sensor, WINDOW[1], WINDOW)
    rbf_settings = scenario.decoupler.settings_of("rbf")
    gain = rbf_settings.adaptation_gain  # 1e4 ideal, 400 realistic
    sigma = rbf_settings.sigma
    none = run(scenario, {"decoupler.type": "none"})
    rbf = run(scenario, {"decoupler.type": "rbf"})
    mask = none.log.window(*WINDOW)
    phi = rbf.activations[mask]
    k = effective_gain(gain, phi)
    single_0 = run(
        scenario,
        {**SINGLE_UNIT, "decoupler.rbf.adaptation_gain": k, "decoupler.rbf.sigma": 0.0},
    )
    single_s = run(
        scenario,
        {
            **SINGLE_UNIT,
            "decoupler.rbf.adaptation_gain": k,
            "decoupler.rbf.sigma": sigma,
        },
    )
    default = run(scenario, {"decoupler.type": "prediction_error"})
    loop = IntegralLoop.from_scenario(scenario, k)
    # what any weights of the paper's network could represent, on its own run
    accel = rbf.log.a[mask, : rbf.log.n_macro]  # true macro acceleration
    modulated = np.hstack([phi, phi * accel])
    base = none.metrics.rms_error_m
    cases = {
        "none": none.metrics,
        "rbf": rbf.metrics,
        "single_unit_sigma0": single_0.metrics,
        "single_unit_sigma": single_s.metrics,
        "prediction_error": default.metrics,
    }
    out = {
        "scenario": scenario.name,
        "adaptation_gain": gain,
        "sigma": sigma,
        "mean_phi_t_phi": float(np.mean(np.sum(phi * phi, axis=1))),
        "effective_gain": k,
        "single_unit_mean_phi": float(np.mean(single_0.activations[mask])),
        "coupling_rms_axis_m_s2": rms_axes(none.coupling[mask]),
        "coupling_change_rms_axis_m_s2": rms_axes(
            (single_0.coupling - none.coupling)[mask]
        ),
        # learning rate of each weight direction: Gamma times these
        "phi_correlation_eigenvalues": np.linalg.eigvalsh(phi.T @ phi / phi.shape[0])[
            ::-1
        ].tolist(),
        "explained_by_phi": explained(rbf.coupling[mask], phi),
        "explained_by_phi_and_accel": explained(rbf.coupling[mask], modulated),
        "cases": {},
    }
    for name, metrics in cases.items():
        out["cases"][name] = {
            "rms_error_m": metrics.rms_error_m,
            "rms_error_axis_m": metrics.rms_error_axis_m,
            "reduction": base / metrics.rms_error_m,
        }
    pred = predicted(loop, none.coupling, mask, scenario.sensor.end_point.noise_m)
    pred["reduction"] = base / pred["rms_error_m"]
    pred["spectral_radius"] = loop.spectral_radius()
    out["cases"]["prediction"] = pred
    own = predicted(loop, single_0.coupling, mask, scenario.sensor.end_point.noise_m)
    out["cases"]["prediction_own_coupling"] = own
    return out


def windows(log, start: float, stop: float, width: float):
    """Mid times and RMS error norm of consecutive windows."""
    edges = np.arange(start, stop + 1e-9, width)
    mids, rms = [], []
    for lo, hi in itertools.pairwise(edges):
        mask = log.window(lo, hi)
        mids.append(0.5 * (lo + hi))
        rms.append(rms_norm(log.error[mask]))
    return mids, rms


def learning_curve(experiment: str, sensor: str, k: float) -> dict:
    """RMS per 2 s window over a 60 s run for each decoupler."""
    scenario = scenario_for(experiment, sensor, LONG, (10.0, LONG))
    runs = {
        "none": run(scenario, {"decoupler.type": "none"}),
        "rbf": run(scenario, {"decoupler.type": "rbf"}),
        "single_unit": run(
            scenario,
            {
                **SINGLE_UNIT,
                "decoupler.rbf.adaptation_gain": k,
                "decoupler.rbf.sigma": 0.0,
            },
        ),
        "prediction_error": run(scenario, {"decoupler.type": "prediction_error"}),
    }
    curves = {name: windows(r.log, 0.0, LONG, BIN) for name, r in runs.items()}
    loop = IntegralLoop.from_scenario(scenario, k)
    none = runs["none"]
    det = loop.simulate(none.coupling)
    noise = scenario.sensor.end_point.noise_m * loop.noise_gain()
    mids, rms = [], []
    for lo in np.arange(0.0, LONG - 1e-9, BIN):
        mask = none.log.window(lo, lo + BIN)
        mids.append(lo + 0.5 * BIN)
        rms.append(float(np.sqrt(rms_norm(det[mask]) ** 2 + 2.0 * noise**2)))
    curves["prediction"] = (mids, rms)
    out = {"scenario": scenario.name, "effective_gain": k, "window_s": BIN}
    for name, (t, values) in curves.items():
        values = np.asarray(values)
        t = np.asarray(t)
        late = t > 10.0
        first = int(np.argmax(late))  # the 10-12 s window
        slope = np.polyfit(t[late], np.log(values[late]), 1)[0]
        out[name] = {
            "t_mid_s": t.tolist(),
            "rms_m": values.tolist(),
            "rms_10_12_m": float(values[first]),
            "rms_58_60_m": float(values[-1]),
            "last_over_first": float(values[-1] / values[first]),
            "log_slope_per_10s": float(10.0 * slope),
        }
    return out, curves


def attenuation_table(loop: IntegralLoop, frequencies) -> dict:
    """Discrete vs continuous attenuation of a sinusoid at each frequency."""
    omega = 2.0 * np.pi * np.asarray(frequencies, dtype=float)
    q_rate = loop.kd - loop.lam  # Assumption 3 holds for the paper's gains
    return {
        "gain": loop.gain,
        "frequency_hz": list(frequencies),
        "discrete": loop.attenuation(omega).tolist(),
        "continuous": integral_attenuation(omega, loop.gain, q_rate, loop.dt).tolist(),
    }


def main(argv=None) -> None:
    """Run the ablation and the learning curves; write JSON and figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/what_the_network_learns")
    parser.add_argument("--figures", help="figure directory (default: --out)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures = Path(args.figures or out)
    results = {"ablation": {}, "learning_curve": {}}
    panels = {}
    for experiment in EXPERIMENTS:
        for sensor in SENSORS:
            key = f"{experiment}_{sensor}"
            ab = ablation(experiment, sensor)
            results["ablation"][key] = ab
            if sensor == "ideal":
                loop = IntegralLoop.from_scenario(
                    load_scenario(EXPERIMENTS[experiment]), ab["effective_gain"]
                )
                results.setdefault("attenuation", {})[experiment] = attenuation_table(
                    loop, (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
                )
            cases = ab["cases"]
            print(
                f"{key}: k = {ab['effective_gain']:.4g}; RMS [um] none "
                f"{cases['none']['rms_error_m'] * 1e6:.2f}, rbf "
                f"{cases['rbf']['rms_error_m'] * 1e6:.3f}, single "
                f"{cases['single_unit_sigma0']['rms_error_m'] * 1e6:.3f}, "
                f"prediction {cases['prediction']['rms_error_m'] * 1e6:.3f}, "
                f"default {cases['prediction_error']['rms_error_m'] * 1e6:.3f}",
                flush=True,
            )
            lc, curves = learning_curve(experiment, sensor, ab["effective_gain"])
            results["learning_curve"][key] = lc
            panels[f"{experiment}, {sensor} (Gamma = {ab['adaptation_gain']:g})"] = {
                k: v for k, v in curves.items() if k != "none"
            }
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    plot_learning_curves(
        panels,
        figures / "learning_curves.png",
        "RMS true error per 2 s window over 60 s (dashed: integral-loop prediction)",
    )
    print(f"results in {out}/results.json, figures in {figures}/")


if __name__ == "__main__":
    main()
