"""Shared by the example scripts: run a shipped scenario and print the result."""

from __future__ import annotations

import argparse

from mmnn.experiments import load_scenario, run_scenario


def run_shipped(name: str, default_out: str) -> None:
    """Run scenario ``name`` with its no-decoupler twin; print the figures."""
    parser = argparse.ArgumentParser(description=f"Run the {name} scenario.")
    parser.add_argument("--out", default=default_out, help="output directory")
    parser.add_argument("--duration", type=float, help="shorter run [s]")
    args = parser.parse_args()
    scenario = load_scenario(name)
    if args.duration:
        scenario = scenario.with_duration(args.duration)
    result = run_scenario(scenario, out_dir=args.out)
    base, case = result.baseline.metrics, result.metrics
    print(scenario.description)
    print(
        f"  without decoupler: RMS error {base.rms_error_m * 1e3:.4f} mm, "
        f"flange {base.flange_peak_to_peak_m * 1e3:.1f} mm peak to peak"
    )
    print(f"  with the network : RMS error {case.rms_error_m * 1e3:.5f} mm")
    print(f"  RMS(none)/RMS(rbf) = {result.reduction:.1f}; results in {args.out}/")
