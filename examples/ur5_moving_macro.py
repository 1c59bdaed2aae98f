"""Run the shipped scenario `ur5_moving`.

See mmnn/scenarios/ur5_moving.toml.

python examples/ur5_moving_macro.py [--out out/ur5_moving] [--duration S]
"""

from _run import run_shipped

if __name__ == "__main__":
    run_shipped("ur5_moving", "out/ur5_moving")
