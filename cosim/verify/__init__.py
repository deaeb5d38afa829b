"""`cosim verify`: from a robot and a pipe route to a verdict on its springs, motors and
gains, in one pass of the project's tools with one set of conventions.

1. Springs: the quasi-static design (cosim.design.vertical_design, equal traction sharing
   as the drives make) at each straight leg's inclination, at the design mu (the wall's
   less DESIGN_MARGIN); the set whose worst leg needs the least friction is kept. An elbow
   adds the posture-solving passage of those springs (cosim.design.passage).
2. The drives' need with their losses (cosim.design.drives) at the operating speed.
3. The co-simulation of the route with those springs at the creep speed and at the
   operating speed, over the CAN bus (cosim.run; an elbow by the elbow map's runner).
4. The loops of the drives at that design point (cosim.tuning, `tune loops`).
Every requirement is a Requirement; the verdict is that every one holds.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from cosim.design.params import DEFAULT_CRAWL_SPEED, DEFAULT_INNER_WALL_RADIUS, DEFAULT_SHARING, RobotParams

from .requirements import Requirement, from_check, loop_margins
from .route import START_S, Route

# The springs are designed for 20 % less friction than the wall's: the drives share the
# weight 31 / 39 / 30 % (docs/cosim.md), so the module that carries most needs 1.18 times
# the equal-sharing design's friction, and the start ramp's acceleration adds a few per cent.
DESIGN_MARGIN = 0.2
CREEP_SPEED = 0.0125           # m/s, the elbow map's (halving it changes no outcome there)
STRAIGHT_TRAVEL = {"creep": 0.2, "operating": 0.5}   # m, on a straight route
SETTLE_S = 0.5                 # s, the robot settles in the pipe, its drives holding, before it crawls
MIN_RAMP_S = 0.2               # s, a scenario's default speed ramp


def ramp_time(speed: float, mu: float, mu_needed: float, g: float) -> float:
    """The speed ramp of a run: at half the acceleration the friction margin allows (at
    acceleration a the tracks must carry the weight times 1 + a/g along a vertical pipe,
    so they hold while mu_needed (1 + a/g) <= mu), never shorter than MIN_RAMP_S."""
    room = mu / mu_needed - 1 if mu_needed > 0 else math.inf
    if room <= 0:
        return MIN_RAMP_S
    return max(MIN_RAMP_S, abs(speed) / (0.5 * g * room))
CHECKS = ("no_slip", "climbs", "drive_torque_within_saturation", "hinge_within_limits", "velocity_tracking",
          "can_bus_within_design")


@dataclasses.dataclass(frozen=True)
class Springs:
    stiffness: tuple[float, ...]        # N m/rad
    preload: tuple[float, ...]          # rad
    design_mu: float
    inclination: float                  # rad, the leg they were designed for
    drive_torque: tuple[float, ...]     # N m per drive of each module, at that leg
    mu_needed: float                    # on the worst straight leg, equal sharing

    def to_dict(self) -> dict[str, Any]:
        return {"stiffness_Nm_per_deg": [k * math.pi / 180 for k in self.stiffness],
                "preload_deg": [math.degrees(q) for q in self.preload], "design_mu": self.design_mu,
                "designed_for_inclination_deg": math.degrees(self.inclination),
                "mu_needed_equal_sharing": self.mu_needed, "traction_sharing": DEFAULT_SHARING}


def design_springs(robot: RobotParams, route: Route, mu: float) -> Springs:
    """Minimum-torque springs for the route's straight legs (see the module's step 1)."""
    from cosim.design import vertical_design
    from cosim.design.model import pipe_inclination
    from cosim.design.vertical import friction_needed

    design_mu = mu * (1 - DESIGN_MARGIN)
    angles = sorted(set(route.design_angles()))
    best = None
    for a in angles:
        d = vertical_design(robot, design_mu, inclination=a, sharing=DEFAULT_SHARING)
        worst = max(friction_needed(robot, d.stiffness, d.preload, inclination=b, sharing=DEFAULT_SHARING,
                                    rtol=1e-6) for b in angles)
        if best is None or worst < best.mu_needed:
            best = Springs(tuple(d.stiffness), tuple(d.preload), design_mu, pipe_inclination(a)[0],
                           tuple(d.drive_torque), float(worst))
    assert best is not None
    return best


def scenario_doc(route: Route, springs: Springs, speed: float, tag: str, robot_file: Path | None,
                 ramp_s: float) -> dict[str, Any]:
    """The route's scenario at one speed (its duration and stop distance as the elbow map
    sets them for an elbow; a straight route travels STRAIGHT_TRAVEL)."""
    robot: dict[str, Any] = {"start_s": START_S, "zigzag_side": route.zigzag_side}
    if robot_file is not None:
        robot["definition"] = str(Path(robot_file).resolve())
    travel = STRAIGHT_TRAVEL[tag]
    return {"scenario": {"name": f"{tag}", "description": f"cosim verify, route {route.name}, {speed:g} m/s",
                         "duration_s": SETTLE_S + 1.2 * travel / speed + 2 * ramp_s},
            "pipe": route.pipe, "robot": robot,
            "gait": {"speed_m_s": speed, "stop_after_m": travel, "start_s": SETTLE_S, "ramp_s": ramp_s},
            "springs": {"stiffness_Nm_per_deg": [k * math.pi / 180 for k in springs.stiffness],
                        "preload_deg": [math.degrees(q) for q in springs.preload]}}


def cosimulate(route: Route, springs: Springs, speed: float, tag: str, out: Path,
               robot_file: Path | None, ramp_s: float) -> dict[str, Any]:
    """One co-simulation of the route; an elbow route through the elbow map's runner (its
    duration by its speed, and the posture-solving passage beside it)."""
    from cosim import scenario as S

    scn = S.parse(scenario_doc(route, springs, speed, tag, robot_file, ramp_s), None, name=tag)
    if route.elbow:
        from cosim.tuning.elbow_map import elbow_runner
        return elbow_runner(scn, out / tag)
    from cosim.run import run_scenario
    return run_scenario(scn, out / tag, tqdm=False, plots=False)


def run_requirements(runs: dict[str, dict[str, Any]]) -> list[Requirement]:
    """The co-simulations' checks as requirements, run by run."""
    out = []
    for tag, summary in runs.items():
        if summary.get("verdict") == "invalid":
            v = summary["invalid"]
            out.append(Requirement(f"physics_valid ({tag})", None, float(v["value"]), float(v["limit"]), v["unit"],
                                   "<=", f"cosim/invariants.py {v['invariant']}: {v['body']} at t = "
                                         f"{v['time_s']:.4g} s"))
            continue
        for name in CHECKS:
            if tag == "creep" and name == "can_bus_within_design":
                continue
            r = from_check(name, summary["checks"].get(name), tag)
            if r is not None:
                out.append(r)
    return out


def verify(robot: RobotParams, route: Route, mu: float, out: Path, *, robot_file: Path | None = None,
           speed: float = DEFAULT_CRAWL_SPEED, progress=print) -> dict[str, Any]:
    """The whole verification; returns its JSON document (also written to out/verify.json)."""
    from cosim.design.drives import DRIVE_FMU, drive_needs
    from cosim.master.results import write_json
    from fmus import BUILD_DIR

    robot = dataclasses.replace(robot, pipe_diameter=float(route.pipe["diameter"]))
    progress(f"springs: the quasi-static design for the route's straight legs at mu {mu * (1 - DESIGN_MARGIN):.3g}")
    springs = design_springs(robot, route, mu)
    reqs = [Requirement("springs_hold_straight", springs.mu_needed, None, mu, "", "<=",
                        "the wall's mu; need: cosim.design.friction_needed of the springs on the route's worst "
                        "straight leg, equal traction sharing (the drives')")]
    drives = drive_needs(springs.drive_torque, speed, BUILD_DIR / DRIVE_FMU)
    runs = {}
    for tag, v in (("creep", CREEP_SPEED), ("operating", speed)):
        ramp = ramp_time(v, mu, springs.mu_needed, robot.gravity)
        progress(f"co-simulation at {v:g} m/s ({tag}, speed ramp {ramp:.2g} s) into {out / tag}")
        runs[tag] = cosimulate(route, springs, v, tag, out, robot_file, ramp)
    if route.elbow:
        f = runs["creep"]["figures"]
        stall = f["quasi_static"] == "stall"
        where = f"; inf: it stalls, M1's leading end at s = {f['qs_stall_s_m']:.3f} m" if stall else ""
        reqs.append(Requirement("elbow_passage", math.inf if stall else f["qs_mu_needed"], None, mu, "", "<=",
                                "the wall's mu; need: the posture-solving passage of the springs, creeping "
                                f"(cosim.design.passage){where}"))
        reqs.append(_sea_requirement(f, runs["creep"]))
    reqs += _drive_requirements(drives, runs["operating"])
    reqs += run_requirements(runs)
    progress("loops: the drives' and SEAs' loops linearized at this design point (tune loops)")
    reqs += _loop_requirements(robot, springs, route, out / "tuning")
    first = next((r for r in reqs if not r.passed), None)
    doc = {"robot": dataclasses.asdict(robot), "route": route.name, "pipe": route.pipe, "mu": mu,
           "speed_m_per_s": speed, "creep_speed_m_per_s": CREEP_SPEED, "springs": springs.to_dict(),
           "drives": drives, "requirements": [r.to_dict() for r in reqs],
           "verdict": {"climbs": first is None, "first_failed": None if first is None else first.name,
                       "text": _verdict_text(route, first)}}
    write_json(out / "verify.json", doc)
    return doc


def _drive_requirements(drives: dict[str, Any], operating: dict[str, Any]) -> list[Requirement]:
    steady = (operating.get("checks", {}).get("drive_torque_within_saturation") or {}).get("steady") or {}
    measured = max(steady["mean_Nm"]) if steady.get("mean_Nm") else None
    worst = max(drives["modules"], key=lambda m: m["torque_Nm"])
    src = f"DriveMotor tau_max ({drives['fmu']}); need: the design's torque with the drive's losses at " \
          f"{drives['speed_m_per_s']:g} m/s (cosim.design.drives), measured: the steady mean in the co-simulation"
    i_measured = None if measured is None else measured / worst["tau_max_Nm"] * worst["i_max_A"]
    return [Requirement("drive_torque", worst["torque_Nm"], measured, worst["tau_max_Nm"], "N m", "<=", src),
            Requirement("drive_current", worst["current_A"], i_measured, worst["i_max_A"], "A", "<=",
                        "the drive's current limit i_max = tau_max / (k_t ratio)"),
            Requirement("drive_voltage", worst["voltage_V"], None, worst["V_supply_V"], "V", "<=",
                        "the supply V_supply (DriveMotor); need: R_a i + k_e ratio w at the crawl speed")]


def _sea_requirement(figures: dict[str, Any], creep: dict[str, Any]) -> Requirement:
    """The SEA hinges' torque through the elbow: the passage's largest |hinge torque| (the
    position loops holding the folds: at a held fold the gearmotor has no loss, so the
    need is the torque itself) and the creeping run's largest |SEA torque|."""
    from cosim.design.drives import fmu_parameters
    from fmus import BUILD_DIR

    tau_max = fmu_parameters(BUILD_DIR / "HingeSEA.fmu")["tau_max"]
    hinge = (creep.get("checks", {}).get("hinge_within_limits") or {})
    return Requirement("sea_hinge_torque_elbow", figures.get("qs_max_hinge_torque_Nm"), hinge.get("peak_sea_torque_Nm"),
                       tau_max, "N m", "<=", "HingeSEA tau_max; need: the posture-solving passage's largest |hinge "
                       "torque|, measured: the creeping run's largest |SEA torque|")


def _loop_requirements(robot: RobotParams, springs: Springs, route: Route, out: Path) -> list[Requirement]:
    """The loops' margins and the SEA requirements of `tune loops` at this design point
    (the hypothetical over-the-bus figures left out: the drives close their loops)."""
    from cosim.tuning.report import tune_loops

    rc = _inner_wall_radius(route)
    doc = tune_loops(out, pipe_diameter=robot.pipe_diameter, mu=springs.design_mu, plots=False, robot=robot,
                     inner_wall_radius=DEFAULT_INNER_WALL_RADIUS if rc is None else rc)
    keep = ["sea_hinge_torque", "sea_hinge_angle_under_wall_moment", "drive_start_ramp_torque_request",
            "drive_start_ramp_voltage_request"] + (["sea_position_settling_time"] if route.elbow else [])
    out_reqs = []
    for r in doc["requirements"]:
        if r["name"] in keep:
            out_reqs.append(Requirement(r["name"], r["value"], None, r["limit"], r["unit"], r["relation"], r["source"]))
    return out_reqs + loop_margins(doc["loops"])


def _inner_wall_radius(route: Route) -> float | None:
    for seg in route.pipe["segment"]:
        if seg.get("type") == "elbow":
            if "inner_wall_radius" in seg:
                return float(seg["inner_wall_radius"])
            return float(seg["centreline_radius"]) - float(seg.get("diameter", route.pipe["diameter"])) / 2
    return None


def _verdict_text(route: Route, first: Requirement | None) -> str:
    if first is None:
        return f"the design climbs the route {route.name}: every requirement holds"
    return f"the design does not climb the route {route.name}: first failed requirement {first.name}"


__all__ = ["DESIGN_MARGIN", "Requirement", "Route", "Springs", "design_springs", "verify"]
