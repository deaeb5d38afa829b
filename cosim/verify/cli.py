"""`python -m cosim verify [ROBOT.toml] --pipe-diameter D --mu MU --route ROUTE [--json]`:
design, co-simulate and judge a robot on a pipe route (cosim.verify).

Exit code 0 when every requirement holds, 1 when one does not, 2 on bad input.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from cosim.command import check_output_dir
from cosim.design.params import DEFAULT_CRAWL_SPEED

from .route import NAMED, RouteError, parse_route


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify", allow_abbrev=False, help="does this robot climb this route: springs, drives, gains, bus",
        description="Design the springs for the route (quasi-static), co-simulate the robot over it at a creep and "
                    "at the operating speed, analyse the drives' loops, and judge every requirement: one a line, "
                    "PASS/FAIL with the number, its limit and where the limit comes from. Exit 0: every "
                    "requirement holds; 1: one does not; 2: bad input.")
    p.add_argument("robot", nargs="?", type=Path, default=None, metavar="ROBOT.toml",
                   help="the robot: a TOML file with a [robot] table of the design tool's keys (default paper "
                        "Table I)")
    p.add_argument("--pipe-diameter", type=float, required=True, metavar="D", help="pipe inner diameter [m]")
    p.add_argument("--mu", type=float, required=True, help="wall friction coefficient")
    p.add_argument("--route", required=True,
                   help=f"{', '.join(NAMED)} (M1/M3 on the upper wall; an elbow's on its inner wall), or a .toml "
                        "file with a scenario's [pipe] table")
    p.add_argument("--speed", type=float, default=DEFAULT_CRAWL_SPEED, metavar="M/S",
                   help=f"operating crawl speed [m/s] ({DEFAULT_CRAWL_SPEED:g}); the creep runs at 0.0125")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="where the runs and verify.json go (default results/verify/<route>)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=main)


def _bad(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def main(ns: argparse.Namespace) -> int:
    from cosim.scenario import ScenarioError, robot_definition

    for name, value, lo, hi in (("--pipe-diameter", ns.pipe_diameter, 0.0, 1.0), ("--mu", ns.mu, 0.0, 2.0),
                                ("--speed", ns.speed, 0.0, 1.0)):
        if not (math.isfinite(value) and lo < value <= hi):
            return _bad(f"{name} {value:g}: allowed ({lo:g}, {hi:g}]")
    try:
        route = parse_route(ns.route, ns.pipe_diameter, ns.mu)
        robot = robot_definition(None, None if ns.robot is None else str(ns.robot.resolve()))
    except (RouteError, ScenarioError) as exc:
        return _bad(str(exc))
    from cosim.run import RESULTS

    out = check_output_dir(ns.out or RESULTS / "verify" / route.name.replace(":", "_"))
    from . import verify

    quiet = (lambda *_: None) if ns.json else (lambda text: print(text, file=sys.stderr, flush=True))
    doc = verify(robot, route, ns.mu, out, robot_file=ns.robot, speed=ns.speed, progress=quiet)
    if ns.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
        print(report(doc))
    return 0 if doc["verdict"]["climbs"] else 1


def report(doc: dict) -> str:
    from .requirements import line

    s = doc["springs"]
    lines = [f"route {doc['route']}: D = {doc['pipe']['diameter']:g} m, mu = {doc['mu']:g}, operating "
             f"{doc['speed_m_per_s']:g} m/s, creep {doc['creep_speed_m_per_s']:g} m/s",
             "springs (N m/deg): " + ", ".join(f"{k:.4g}" for k in s["stiffness_Nm_per_deg"])
             + f"; preload (deg) {', '.join(f'{q:g}' for q in s['preload_deg'])}; designed for mu "
               f"{s['design_mu']:.3g} at {s['designed_for_inclination_deg']:g} deg, {s['traction_sharing']} sharing",
             ""]
    lines += [line(r) for r in doc["requirements"]]
    lines += ["", doc["verdict"]["text"]]
    return "\n".join(lines)
