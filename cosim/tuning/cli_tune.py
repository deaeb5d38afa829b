"""`python -m cosim tune loops [--out DIR] [--json]`: linear analysis of the actuator loops
(margins, bandwidth, step figures, requirements from the design) into DIR/loops.md,
DIR/loops.json and PNG plots; default DIR results/tuning."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cosim.design.errors import DesignError
from cosim.design.params import DEFAULT_DESIGN_MU, DEFAULT_INNER_WALL_RADIUS

from .linearize import TuningError
from .loops import loop_names

DEFAULT_OUT = Path("results/tuning")


def tune_subparsers(subparsers: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """The sub-commands of `tune`, created once and shared by every tuning CLI module."""
    parser = subparsers.choices.get("tune")
    if parser is None:
        parser = subparsers.add_parser("tune", help="actuator tuning studies (loops, ...)",
                                       description="Actuator tuning studies.")
        parser.set_defaults(tune_subparsers=parser.add_subparsers(dest="study", metavar="STUDY", required=True))
    return parser.get_default("tune_subparsers")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = tune_subparsers(subparsers).add_parser(
        "loops", help="linear analysis of the drives' loops: margins, bandwidth, steps, requirements",
        description="Linearize the actuator FMUs at their operating points, cut each drive loop at its "
                    "controller output and report margins, bandwidth, step figures and the requirements "
                    "derived from the design. Writes DIR/loops.md, DIR/loops.json and PNG plots.")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output directory (default {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="also print the JSON document on stdout")
    p.add_argument("--loop", action="append", metavar="NAME", dest="loops",
                   help="analyse only this loop (repeatable): " + ", ".join(loop_names()))
    p.add_argument("--set", action="append", metavar="ACTUATOR.PARAMETER=VALUE", dest="sets", default=[],
                   help="FMU parameter override, e.g. DriveMotor.w_vel=150 or HingeSEA.K_p_pos=1 (repeatable)")
    p.add_argument("--pipe-diameter", type=float, default=None, metavar="M",
                   help="pipe diameter of the design point [m] (default: RobotParams, 0.075)")
    p.add_argument("--mu", type=float, default=None,
                   help=f"friction coefficient of the design point (default {DEFAULT_DESIGN_MU:g})")
    p.add_argument("--inner-wall-radius", type=float, default=DEFAULT_INNER_WALL_RADIUS, metavar="M",
                   help=f"inner-wall bend radius of the design point [m] (default {DEFAULT_INNER_WALL_RADIUS:g})")
    p.add_argument("--robot", type=Path, default=None, metavar="ROBOT.toml",
                   help="the robot: a TOML file with a [robot] table of the design tool's keys (default paper "
                        "Table I)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR", help="where the FMUs are (default fmus/build)")
    p.set_defaults(handler=main)


# The bus-delay requirements ask what would happen if the host closed a loop over CAN,
# which none does: the drives close their loops (docs/tuning.md, Requirements).
HYPOTHETICAL = "  (hypothetical: if the host closed this loop over CAN; the drive closes it, docs/tuning.md)"


def parse_sets(items: list[str]) -> dict[str, dict[str, float | bool]]:
    """['DriveMotor.w_vel=150', ...] -> {'DriveMotor': {'w_vel': 150.0}}."""
    out: dict[str, dict[str, float | bool]] = {}
    for item in items:
        key, eq, text = item.partition("=")
        actuator, dot, name = key.strip().partition(".")
        if not (eq and dot and name and text.strip()):
            raise TuningError(f"--set {item!r}: expected ACTUATOR.PARAMETER=VALUE, e.g. DriveMotor.w_vel=150")
        low = text.strip().lower()
        if low in ("true", "false"):
            value: float | bool = low == "true"
        else:
            try:
                value = float(text)
            except ValueError:
                raise TuningError(f"--set {item!r}: {text!r} is neither a number nor true/false") from None
        out.setdefault(actuator, {})[name] = value
    return out


def main(ns: argparse.Namespace) -> int:
    from cosim.scenario import ScenarioError, robot_definition

    from .report import tune_loops

    try:
        robot = None if ns.robot is None else robot_definition(None, str(ns.robot.resolve()))
        doc = tune_loops(ns.out, names=ns.loops, overrides=parse_sets(ns.sets), pipe_diameter=ns.pipe_diameter,
                         mu=ns.mu, inner_wall_radius=ns.inner_wall_radius, plots=not ns.no_plots, fmu_dir=ns.fmu_dir,
                         robot=robot)
    except (TuningError, DesignError, ScenarioError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if ns.json:
        print(json.dumps(doc, indent=2))
    else:
        for q in doc["requirements"]:
            what = HYPOTHETICAL if q["name"].endswith("_with_bus_delay") else ""
            print(f"{'pass' if q['passed'] else 'FAIL':>4}  {q['name']}: {q['value']:.4g} {q['relation']} "
                  f"{q['limit']:.4g} {q['unit']}{what}")
        print(f"wrote {ns.out / 'loops.md'}, {ns.out / 'loops.json'}")
    return 0
