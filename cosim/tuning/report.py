"""`tune loops`: analyse every loop, derive the requirements, write DIR/loops.md,
DIR/loops.json and the PNGs."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import cast

import numpy as np

from cosim.design.params import DEFAULT_INNER_WALL_RADIUS, RobotParams
from cosim.master.results import write_json

from .crosscheck import StepCheck, step_check, steppable
from .design_point import DesignPoint, design_point
from .linearize import ACTUATORS
from .loops import LoopResult, analyse_all
from .requirements import Requirement, derive


def tune_loops(out: Path, *, names: Sequence[str] | None = None,
               overrides: Mapping[str, Mapping[str, float | bool]] | None = None,
               pipe_diameter: float | None = None, mu: float | None = None,
               inner_wall_radius: float = DEFAULT_INNER_WALL_RADIUS, plots: bool = True,
               fmu_dir: Path | None = None, robot: RobotParams | None = None) -> dict:
    """The whole study (of `robot`, default paper Table I); returns the JSON document it wrote."""
    dp = design_point(pipe_diameter, mu, inner_wall_radius, robot=robot)
    results = analyse_all(dp, names, overrides, fmu_dir=fmu_dir)
    checks = {r.key: step_check(r.fmu) for r in results if steppable(r.fmu)}
    reqs = derive(results, dp)
    out.mkdir(parents=True, exist_ok=True)
    images: dict[str, list[str]] = {}
    if plots:
        from . import plots as P
        for r in results:
            stem = r.key.replace(".", "_")
            images[r.key] = [P.bode(r, out / f"{stem}_bode.png").name,
                             P.step(r, out / f"{stem}_step.png", checks.get(r.key)).name]
    doc = to_json(dp, results, checks, reqs, images)
    write_json(out / "loops.json", doc)
    (out / "loops.md").write_text(markdown(dp, results, checks, reqs, images))
    return doc


# -- JSON ------------------------------------------------------------------------------------
def _clean(v: object) -> object:
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v + 0.0 if math.isfinite(v) else None        # inf/nan -> null (none / undefined)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, Mapping):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def loop_record(r: LoopResult, check: StepCheck | None, images: list[str]) -> dict:
    s = r.fmu.spec
    return {
        "loop": r.key, "summary": s.summary, "reference": s.reference, "output": s.output,
        "cut": {"signal": s.cut.signal, "inject": s.cut.inject},
        "opened": [{"signal": c.signal, "inject": c.inject} for c in s.opened],
        "operating_point": s.operating_point, "operating_values": r.fmu.operating_point,
        "parameters_set": dict(r.fmu.applied),
        "loop_states": list(r.fmu.L.state_labels), "closed_loop_poles": _poles(r),
        "margins": r.margins.to_dict(),
        "phase_margin_with_bus_delay_deg": r.phase_margin_can_deg, "bus_delay_s": r.can_delay,
        "closed_loop": r.closed.to_dict(),
        "analytic_relative_gap": r.analytic_gap,
        "fmu_step_check": None if check is None else {
            "step": check.step, "unit": check.unit, "final": check.final, "max_error": check.max_error,
            "relative_error": check.relative_error, "tolerance": check.tolerance, "passed": check.passed},
        "plots": images,
    }


def _poles(r: LoopResult) -> list[list[float]]:
    p: np.ndarray | list[complex] = np.linalg.eigvals(np.asarray(r.fmu.T.A, float)) if r.fmu.T.nstates else []
    return [[float(z.real), float(z.imag)] for z in sorted(p, key=lambda z: (z.real, z.imag))]


def to_json(dp: DesignPoint, results: Sequence[LoopResult], checks: Mapping[str, StepCheck],
            reqs: Sequence[Requirement], images: Mapping[str, list[str]]) -> dict:
    return cast(dict, _clean({
        "design_point": dp.to_dict(),
        "loops": [loop_record(r, checks.get(r.key), images.get(r.key, [])) for r in results],
        "requirements": [q.to_dict() for q in reqs],
        "all_requirements_passed": all(q.passed for q in reqs),
    }))


# -- markdown --------------------------------------------------------------------------------
def _f(v: float, digits: int = 3) -> str:
    if v is None or not math.isfinite(v):
        return "none" if v == math.inf else "-"
    return f"{v:.{digits}g}"


def _ms(v: float) -> str:
    return _f(v * 1e3) if math.isfinite(v) else _f(v)


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(headers) + " |", "|" + "|".join(" --- " for _ in headers) + "|"] + \
           ["| " + " | ".join(r) + " |" for r in rows]


def markdown(dp: DesignPoint, results: Sequence[LoopResult], checks: Mapping[str, StepCheck],
             reqs: Sequence[Requirement], images: Mapping[str, list[str]]) -> str:
    bus_loops = {q.loop for q in reqs if q.name.endswith("_with_bus_delay")}
    lines = [
        "# Actuator loops: linear analysis",
        "",
        "Written by `python -m cosim tune loops`; how the loops are cut and what the figures mean: "
        "`docs/tuning.md`.",
        "",
        f"Design point: pipe D = {dp.pipe_diameter:g} m, mu = {dp.mu:g}, bend inner-wall radius "
        f"Rc = {dp.inner_wall_radius:g} m. Climb drive torque {dp.drive_torque:.4f} N m (module {dp.drive_module}); "
        f"largest hinge torque {max(dp.hinge_torques):.3f} N m; crawl speed {dp.crawl_speed:g} m/s; "
        f"host period {dp.host_period * 1e3:g} ms, bus delay in the loop {dp.can_delay * 1e3:g} ms.",
        "",
        "Columns: gain crossover w_c (the one with the smallest phase margin), phase margin PM, gain "
        "margin GM ('none': the phase never reaches -180 deg), sensitivity peak Ms = max |1/(1+L)|, "
        "closed-loop -3 dB bandwidth, step overshoot and 2 % settling time, delay margin (the loop delay "
        "that removes the phase margin), PM with the bus delay (loops whose setpoint the host sends), "
        "largest relative difference of L between the FMU cut and the hand-built model, and the FMU's own "
        "small-step response against the linear one (largest difference, % of the final value).",
        "",
    ]
    for act in ACTUATORS:
        rows = [r for r in results if r.fmu.spec.actuator == act]
        if not rows:
            continue
        lines += [f"## {act}", ""]
        table = []
        for r in rows:
            m, c, chk = r.margins, r.closed, checks.get(r.key)
            table.append([
                r.fmu.spec.loop, f"`{r.fmu.spec.cut.signal}`", _f(m.crossover, 4), _f(m.phase_margin_deg),
                _f(m.gain_margin_db), _f(m.sensitivity_peak), _f(c.bandwidth, 4), _f(c.overshoot_pct),
                _ms(c.settling_time), _ms(m.delay_margin),
                _f(r.phase_margin_can_deg) if r.key in bus_loops else "-",
                "yes" if c.stable else f"NO ({c.slowest_pole:.3g} 1/s)", f"{r.analytic_gap:.1e}",
                "-" if chk is None else f"{100 * chk.relative_error:.3f} %" + ("" if chk.passed else " FAIL"),
            ])
        lines += _table(["loop", "cut at", "w_c [rad/s]", "PM [deg]", "GM [dB]", "Ms", "bandwidth [rad/s]",
                         "overshoot [%]", "settling [ms]", "delay margin [ms]", "PM with bus delay [deg]",
                         "stable", "FMU vs analytic L", "FMU step"], table)
        lines.append("")
        for r in rows:
            s = r.fmu.spec
            set_ = ", ".join(f"{k} = {v:g}" if not isinstance(v, bool) else f"{k} = {str(v).lower()}"
                             for k, v in r.fmu.applied.items()) or "FMU defaults"
            lines.append(f"- **{s.loop}**: {s.summary}; reference `{s.reference}` -> `{s.output}`; "
                         f"operating point: {s.operating_point}; parameters set: {set_}."
                         + (" Plots: " + ", ".join(f"[{n}]({n})" for n in images.get(r.key, []))
                            if images.get(r.key) else ""))
        lines.append("")
    if reqs:
        lines += ["## Requirements", ""]
        lines += _table(["#", "requirement", "loop", "value", "limit", "result"],
                        [[str(k), q.name, q.loop, f"{q.value:.4g} {q.unit}", f"{q.relation} {q.limit:.4g} {q.unit}",
                          "pass" if q.passed else "**FAIL**"] for k, q in enumerate(reqs, 1)])
        lines += ["", "Where the numbers come from:", ""]
        lines += [f"{k}. `{q.name}`: {q.source}." for k, q in enumerate(reqs, 1)]
        failed = [q.name for q in reqs if not q.passed]
        lines += ["", f"{len(reqs) - len(failed)} of {len(reqs)} requirements pass"
                  + (": failing " + ", ".join(f"`{n}`" for n in failed) + "." if failed else ".")]
    return "\n".join(lines) + "\n"
