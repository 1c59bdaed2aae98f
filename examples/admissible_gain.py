"""Largest stable adaptation gain for each order of update and use.

Bisects Gamma on the paper's experiment A (6 s runs, sigma = 0 so the loop is
linear in the weights) for ``use_then_update`` and ``update_then_use``, and
prints the two limits and their ratio. A run counts as stable when it does
not diverge and its RMS error over 3-6 s stays below 1 mm. A gain the library
refuses to build (its one-step adaptation loop is unstable at a centre,
Gamma dt^2 phi^T phi >= 4) counts as unstable.

    python examples/admissible_gain.py
"""

from __future__ import annotations

import dataclasses
import math

from mmnn.errors import InvalidParameter
from mmnn.experiments import load_scenario
from mmnn.experiments.sweep import patched, run_point


def stable(scenario, order: str, gain: float) -> bool:
    """Whether the run with this order and gain stays bounded and accurate."""
    point = {
        "decoupler.rbf.adaptation_gain": gain,
        "decoupler.rbf.order": order,
        "decoupler.rbf.sigma": 0.0,
    }
    try:
        result = run_point(patched(scenario, point))
    except InvalidParameter as err:
        if err.name != "adaptation_gain":
            raise
        return False  # refused: unstable by the one-step bound
    return not result["diverged"] and result["rms_error_m"] < 1e-3


def limit(scenario, order: str, low: float, high: float, steps: int = 12) -> tuple:
    """Bisect (geometrically) between a stable ``low`` and an unstable ``high``."""
    if not stable(scenario, order, low) or stable(scenario, order, high):
        raise RuntimeError(f"{order}: [{low:g}, {high:g}] does not bracket the limit")
    for _ in range(steps):
        mid = math.sqrt(low * high)
        if stable(scenario, order, mid):
            low = mid
        else:
            high = mid
    return low, high


def main() -> None:
    """Print the admissible-gain limits."""
    scenario = load_scenario("paper_a")
    scenario = dataclasses.replace(scenario, duration=6.0, metrics_window=(3.0, 6.0))
    late = limit(scenario, "use_then_update", 1e3, 1e5)
    early = limit(scenario, "update_then_use", 1e5, 1e8)
    for order, (low, high) in (("use_then_update", late), ("update_then_use", early)):
        print(f"{order}: stable up to Gamma ~ {low:.4g} (unstable at {high:.4g})")
    print(f"ratio: {early[0] / late[0]:.0f}")


if __name__ == "__main__":
    main()
