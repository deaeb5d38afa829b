"""How converged a scenario is in the actuator FMUs' solver step: the scenario run with
its RK4 substep (the co-simulation's default, cosim.assembly.FMU_SUBSTEP_S) beside the
same run with a fine one, output by output.

Each output's deviation is the largest |y - y_fine| over the run, over the span
(max - min) of y_fine; outputs that do not move (span <= SPAN_FLOOR in their own unit)
are left out. The actuators' outputs (drive_*, sea_*, roll_*: what the FMUs integrate)
and the robot's (robot.*, where a stick-slip switch can move a whole trajectory) are
reported apart, with every check's verdict in both runs. The limit, 1e-4 of each output's
span against RK4 at a tenth of the substep, is what a faster solver step must meet
(issue: a stiff-aware step for 50x real time).
"""
from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ACTUATOR_TYPES = ("DriveMotor", "HingeSEA", "RollMotor")
GROUPS = {"actuators": ("drive_", "sea_", "roll_"), "robot": ("robot.",)}
SPAN_FLOOR = 1e-9
LIMIT = 1e-4           # of each output's span
FINE_RATIO = 10        # the fine step: the substep over this


@dataclass(frozen=True)
class Worst:
    """The output of a group farthest from the fine run."""

    output: str
    deviation: float     # max |y - y_fine|, the output's unit
    span: float          # max - min of y_fine
    ratio: float         # deviation / span
    over_limit: int      # outputs of the group above the limit
    compared: int        # outputs of the group compared


@dataclass(frozen=True)
class SubstepCheck:
    """One scenario at its substep against the fine step."""

    scenario: str
    substep_s: float
    fine_s: float
    limit: float
    worst: dict[str, Worst | None]        # per group
    verdicts: dict[str, tuple[bool, bool]]  # check -> (passed at the substep, passed at the fine step)
    rows: int                              # rows compared (both runs', the shorter)

    @property
    def verdicts_same(self) -> bool:
        return all(a == b for a, b in self.verdicts.values())

    @property
    def converged(self) -> bool:
        return self.verdicts_same and all(w is None or w.over_limit == 0 for w in self.worst.values())

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "verdicts_same": self.verdicts_same, "converged": self.converged}


def with_substep(scn: Any, substep_s: float) -> Any:
    """The scenario with every actuator FMU's solver_max_step set (its own overrides kept)."""
    act = {typ: dict(scn.actuators.get(typ, {})) for typ in set(scn.actuators) | set(ACTUATOR_TYPES)}
    for typ in ACTUATOR_TYPES:
        act[typ]["solver_max_step"] = substep_s
    return dataclasses.replace(scn, actuators=act)


def deviations(run: dict[str, np.ndarray], fine: dict[str, np.ndarray], limit: float = LIMIT
               ) -> dict[str, Worst | None]:
    """Per group (GROUPS) its output farthest from the fine run, over the rows both have."""
    n = min(len(run["time_ns"]), len(fine["time_ns"]))
    out: dict[str, Worst | None] = {}
    for group, prefixes in GROUPS.items():
        ratios = []
        for name, ref in fine.items():
            if not name.startswith(prefixes) or name not in run:
                continue
            span = float(np.ptp(ref[:n])) if n else 0.0
            if not span > SPAN_FLOOR:
                continue
            dev = float(np.max(np.abs(run[name][:n] - ref[:n])))
            ratios.append((dev / span if math.isfinite(dev) else math.inf, name, dev, span))
        if not ratios:
            out[group] = None
            continue
        ratio, name, dev, span = max(ratios)
        out[group] = Worst(name, dev, span, ratio, sum(r[0] > limit for r in ratios), len(ratios))
    return out


def substep_check(scn: Any, substep_s: float, fine_s: float, limit: float = LIMIT,
                  out_dir: Path | None = None) -> SubstepCheck:
    """Run the scenario (a cosim.scenario.Scenario) at substep_s and at fine_s into out_dir
    (default a temporary directory) and compare them."""
    from cosim.master import read_results
    from cosim.run import run_scenario

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) if out_dir is None else out_dir
        runs = {}
        for tag, h in (("substep", substep_s), ("fine", fine_s)):
            d = base / f"{scn.name}-{tag}"
            summary = run_scenario(with_substep(scn, h), d, tqdm=False, plots=False)
            runs[tag] = (summary, read_results(d))
    (s_sum, s_data), (f_sum, f_data) = runs["substep"], runs["fine"]
    verdicts = {name: (bool(s_sum["checks"].get(name, {}).get("passed")), bool(c["passed"]))
                for name, c in f_sum["checks"].items()}
    for name, c in s_sum["checks"].items():
        verdicts.setdefault(name, (bool(c["passed"]), False))
    if s_sum.get("verdict") == "invalid" or f_sum.get("verdict") == "invalid":
        verdicts["valid"] = (s_sum.get("verdict") != "invalid", f_sum.get("verdict") != "invalid")
    return SubstepCheck(scn.name, substep_s, fine_s, limit, deviations(s_data, f_data, limit), verdicts,
                        min(len(s_data["time_ns"]), len(f_data["time_ns"])))


def table(results: list[SubstepCheck]) -> str:
    """One row per scenario: the worst output of each group, the outputs over the limit and
    whether every verdict is the same."""
    if not results:
        return ""
    r0 = results[0]
    head = (f"{'scenario':<28} {'worst actuator output':<24} {'dev/span':>9} {'over':>8}  "
            f"{'worst robot output':<24} {'dev/span':>9} {'over':>8}  verdicts")
    lines = [f"RK4 substep {r0.substep_s:g} s against {r0.fine_s:g} s; limit {r0.limit:g} of each output's span",
             head, "-" * len(head)]
    for r in results:
        cells = []
        for group in GROUPS:
            w = r.worst[group]
            cells.append(f"{'-':<24} {'-':>9} {'-':>8}" if w is None else
                         f"{w.output:<24} {w.ratio:>9.2e} {f'{w.over_limit}/{w.compared}':>8}")
        differ = [n for n, (a, b) in r.verdicts.items() if a != b]
        lines.append(f"{r.scenario:<28} " + "  ".join(cells) + "  " + ("same" if not differ else
                                                                       "DIFFER: " + ", ".join(differ)))
    n_ok = sum(r.converged for r in results)
    lines += ["", "over: outputs above the limit, of those compared (a span of at most "
                  f"{SPAN_FLOOR:g} is left out). dev/span: the largest |y - y_fine| over the run, over the fine "
                  "run's span.",
              f"{n_ok} of {len(results)} scenarios converged (every output within the limit, every verdict the same)"]
    return "\n".join(lines)
