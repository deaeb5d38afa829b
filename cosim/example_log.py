"""Regenerate the shipped example log can_bus/examples/horizontal_0p5s.log
(`python -m cosim.example_log`).

It is the traffic of the first 0.5 s of the 'horizontal' scenario with [can] enabled
(start-up: boot-up, NMT start, mode SDOs, enable sequence; then the gait's first ramp),
recorded by the co-simulation itself, so `make replay` reproduces it bit for bit:

    .venv/bin/python -m cosim.example_log
    .venv/bin/python -m cosim replay can_bus/examples/horizontal_0p5s.log --scenario horizontal
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from cosim import scenario as S
from cosim.run import run_scenario

SCENARIO = "horizontal"
DURATION_S = 0.5
LOG = Path(__file__).resolve().parents[1] / "can_bus" / "examples" / "horizontal_0p5s.log"


def make(path: Path = LOG, scenario: str = SCENARIO, duration_s: float = DURATION_S) -> Path:
    """Run `scenario` for duration_s with CAN enabled and copy its can.log to path."""
    scn = S.load(scenario)
    scn = scn.replace("scenario", duration_s=duration_s).replace("can", enabled=True)
    with tempfile.TemporaryDirectory() as tmp:
        run_scenario(scn, Path(tmp), tqdm=False, plots=False)
        shutil.copyfile(Path(tmp) / "can.log", path)
    return path


if __name__ == "__main__":
    p = make()
    print(f"{p}: {p.stat().st_size} bytes")
