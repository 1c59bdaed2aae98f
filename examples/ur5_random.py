"""Run the shipped scenario `ur5_spatial_random`.

See mmnn/scenarios/ur5_spatial_random.toml.

python examples/ur5_random.py [--out out/ur5_spatial_random] [--duration S]
"""

from _run import run_shipped

if __name__ == "__main__":
    run_shipped("ur5_spatial_random", "out/ur5_spatial_random")
