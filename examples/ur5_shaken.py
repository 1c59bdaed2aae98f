"""Run the shipped scenario `ur5_spatial_sinusoid`.

See mmnn/scenarios/ur5_spatial_sinusoid.toml.

python examples/ur5_shaken.py [--out out/ur5_spatial_sinusoid] [--duration S]
"""

from _run import run_shipped

if __name__ == "__main__":
    run_shipped("ur5_spatial_sinusoid", "out/ur5_spatial_sinusoid")
