"""Real-time factor of every scenario (`make bench`): median of repeats, measured in one run.

The component benchmarks (master overhead per FMU-step vs a plain FMPy loop, the robot's
step, the pipe queries) are cosim.master.bench, cosim.robot.bench and cosim.pipe.bench.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from cosim.run import run_scenario
from cosim.scenario import all_scenarios


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("scenarios", nargs="*")
    ns = ap.parse_args(argv)
    names = ns.scenarios or all_scenarios()
    print(f"real-time factor (simulated s per wall s of the run), median of {ns.repeats} [min..max]")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            rtf = []
            for k in range(ns.repeats):
                try:
                    s = run_scenario(name, Path(tmp) / f"{name}-{k}", tqdm=False, plots=False)
                except Exception as exc:  # a scenario that cannot run is reported, not fatal
                    print(f"  {name:<20} did not run: {str(exc).splitlines()[0]}")
                    break
                rtf.append(s["real_time_factor"])
            if rtf:
                print(f"  {name:<20} {statistics.median(rtf):7.1f}x  [{min(rtf):.1f}..{max(rtf):.1f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
