"""The Modelica-to-FMU compiler (python -m fmus)."""
from pathlib import Path

# Where `make fmus` (python -m fmus build-all) puts the actuator FMUs.
BUILD_DIR = Path(__file__).resolve().parent / "build"
