"""Run the shipped scenario `panda_spatial_sinusoid`.

See mmnn/scenarios/panda_spatial_sinusoid.toml.

python examples/panda_shaken.py [--out out/panda_spatial_sinusoid] [--duration S]
"""

from _run import run_shipped

if __name__ == "__main__":
    run_shipped("panda_spatial_sinusoid", "out/panda_spatial_sinusoid")
