"""`python -m cosim design ...`: vertical, bend, elbow, mu-lim, report.

Every option defaults to the paper's value; a TOML file (--config, see config.py) sets
any of them, and the command line overrides the file. Bad input (argparse, parameters,
posture, config) exits with code 2, an infeasible equilibrium with code 1; both print
one `error:` line, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from cosim.command import check_output_file

from .chain import HINGE_LOOP_STIFFNESS, HINGE_TORQUE_LIMIT
from .config import RENAMED_KEYS, ROBOT_KEYS, Settings, build_settings, read_toml
from .errors import DesignError, InfeasibleError
from .model import ZIGZAG_SIDES
from .params import DEFAULT_CRAWL_SPEED, DEFAULT_DESIGN_MU, DEFAULT_INNER_WALL_RADIUS, DEFAULT_SHARING, SHARINGS

if TYPE_CHECKING:
    from .sweep import RcPoint


def _robot_options() -> list[tuple[str, str, type, str]]:
    """(flag, TOML key of [robot], type, help) of every [robot] key, from its declaration."""
    out: list[tuple[str, str, type, str]] = []
    for key, spec in ROBOT_KEYS.items():
        unit = f" [{spec.unit}]" if spec.unit else ""
        default = "" if spec.default is None else f" ({spec.default:g})"
        out.append(("--" + key.replace("_", "-"), key, int if spec.kind == "whole" else float,
                    spec.help + unit + default))
    return out


def _deg(x: float) -> float:
    return math.radians(x)


def _common_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    p.add_argument("--config", metavar="FILE.toml", default=argparse.SUPPRESS,
                   help="TOML settings file ([robot], [design]); the command line wins")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--mu", type=float, default=argparse.SUPPRESS,
                   help=f"wall friction coefficient the springs are designed for ({DEFAULT_DESIGN_MU:g}, as a "
                        "scenario's [springs] design_mu; the paper's acrylic: 0.7)")
    # absent options stay absent (SUPPRESS) so that the TOML file and the defaults show through
    g = p.add_argument_group("robot (paper Table I)")
    for flag, key, typ, text in _robot_options():
        g.add_argument(flag, dest="robot:" + key, type=typ, default=argparse.SUPPRESS,
                       metavar="X", help=text)
    return p


def _design_option(p: argparse.ArgumentParser | argparse._ArgumentGroup, flag: str,
                   key: str, help: str, **kw: Any) -> None:
    kw.setdefault("metavar", "X")
    p.add_argument(flag, dest="design:" + key, default=argparse.SUPPRESS, help=help, **kw)


class _Renamed(argparse.Action):
    """An option of an earlier version: refused with what took its place."""

    def __init__(self, option_strings, dest, now: str = "", **kw):
        super().__init__(option_strings, dest, nargs="?", help=argparse.SUPPRESS, **kw)
        self.now = now

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} is now {self.now}")


def _radius_option(p: argparse.ArgumentParser, help: str) -> None:
    _design_option(p, "--inner-wall-radius", "inner_wall_radius", type=float, help=help)
    p.add_argument("--bend-radius", action=_Renamed, now=f"--inner-wall-radius ({RENAMED_KEYS['bend_radius']})")


def _preload_option(p: argparse.ArgumentParser, help: str = "relaxed spring angles of J1..J4 [deg] (0 -90 -90 0)"
                    ) -> None:
    _design_option(p, "--preload-deg", "preload_deg", type=float, nargs=4, metavar=("Q1", "Q2", "Q3", "Q4"),
                   help=help)


def _inclination_options(p: argparse.ArgumentParser) -> None:
    _design_option(p, "--inclination-deg", "inclination_deg", type=float,
                   help="straight pipe's angle above the horizontal [deg]: 90 climbing up (default), 0 horizontal, "
                        "-90 down")
    _design_option(p, "--zigzag-side", "zigzag_side", choices=ZIGZAG_SIDES, metavar="{upper,lower}",
                   help="the wall M1 and M3 ride on in an inclined pipe, M2 on the other (upper, as a scenario's "
                        "default [robot] zigzag_side)")


def _settings(ns: argparse.Namespace, defaults: dict[str, object] | None = None) -> Settings:
    """The settings of defaults < `defaults` (a command's own [design] defaults) < file < command line."""
    cli: dict[str, dict[str, object]] = {"robot": {}, "design": {}}
    for name, value in vars(ns).items():
        if name.startswith("robot:"):
            key = name.split(":", 1)[1]
            cli["robot"][key] = _deg(value) if key.endswith("_deg") else value
        elif name.startswith("design:"):
            key = name.split(":", 1)[1]
            if key.endswith("_deg"):
                value = (tuple(map(_deg, value)) if isinstance(value, list) else _deg(value))
            cli["design"][key] = value
    if "mu" in ns:
        cli["design"]["mu"] = ns.mu
    file_values = read_toml(ns.config) if "config" in ns else {}
    own = {"design": dict(defaults or {})}
    merged = {sec: {**own.get(sec, {}), **file_values.get(sec, {})} for sec in ("robot", "design")}
    return build_settings(merged, cli, source="command line")


def _guard(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn the design tool's own errors into one stderr line and an exit code."""
    def wrapped(ns: argparse.Namespace) -> int:
        try:
            return run(ns)
        except InfeasibleError as exc:
            print(f"error: infeasible: {exc}", file=sys.stderr)
            return 1
        except DesignError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return wrapped


def _outputs(ns: argparse.Namespace, *names: str) -> None:
    """Refuse an output file that cannot be written before the work that fills it."""
    for name in names:
        if getattr(ns, name):
            check_output_file(getattr(ns, name), "--" + name.replace("_", "-"))


def _given_stiffness(ns: argparse.Namespace) -> np.ndarray | None:
    """--stiffness (N m/deg, the user's edge) in N m/rad, or None when not given."""
    return None if ns.stiffness is None else np.asarray(ns.stiffness) * 180 / math.pi


def _print_json(obj: dict) -> None:
    def clean(v: object) -> object:
        if isinstance(v, float):
            return v + 0.0 if math.isfinite(v) else None      # -0.0 -> 0.0, nan -> null
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    print(json.dumps(clean(obj), indent=2))


def _table(headers: list[str], rows: list[list[object]]) -> str:
    def fmt(v: object) -> str:
        if isinstance(v, float):
            if not math.isfinite(v):
                return "-"
            return f"{(0.0 if abs(v) < 5e-12 else v) + 0.0:.5g}"   # no "-0", no 1e-17
        return str(v)
    cells = [headers] + [[fmt(v) for v in r] for r in rows]
    width = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, width)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in width))
    return "\n".join(lines)


def _ranges(r: list[tuple[float, float]]) -> str:
    def one(a: float, b: float) -> str:
        a, b = math.degrees(a), math.degrees(b)
        return f"{a:.0f}-{b:.0f} deg" if a <= b else f"{a:.0f}-360 and 0-{b:.0f} deg"
    return ", ".join(one(a, b) for a, b in r) or "none"


# -- vertical -------------------------------------------------------------------------

@_guard
def _run_vertical(ns: argparse.Namespace) -> int:
    from .vertical import check_springs, vertical_design
    s = _settings(ns)
    k = _given_stiffness(ns)
    if k is not None:
        chk = check_springs(s.robot, s.mu, k, preload=s.preload, inclination=s.gravity_angle,
                            sharing=ns.sharing)
        if ns.json:
            _print_json(chk.to_dict())
            return 0
        print(f"Fixed springs in the straight pipe: D = {s.robot.pipe_diameter:g} m, {s.where()}, "
              f"mu = {s.mu:g}, {ns.sharing} traction sharing: the robot holds (needs mu >= "
              f"{chk.mu_min_feasible:.4f}).")
        print(_table(["contact", "N [N]", "F [N]"],
                     [[n, a, f] for n, a, f in zip(chk.contact_names, chk.normal_forces,
                                                   chk.friction_forces)]))
        return 0
    d = vertical_design(s.robot, s.mu, inclination=s.gravity_angle, contacts=s.contacts,
                        preload=s.preload, sharing=ns.sharing)
    drives = _drive_needs(d.drive_torque, s.crawl_speed, ns.drive_fmu)
    if ns.json:
        _print_json({**d.to_dict(), "drives": drives})
        return 0
    print(f"Straight-pipe spring design: D = {s.robot.pipe_diameter:g} m, mu = {s.mu:g}, "
          f"{s.where()}, {d.contacts} contact(s) "
          f"per module, {d.sharing} traction sharing")
    print(f"theta1 = {math.degrees(d.theta1):.2f} deg, theta2 = {math.degrees(d.theta2):.2f} "
          "deg (paper eq. vert_theta)\n")
    rows = [[f"J{j + 1}", math.degrees(q), math.degrees(q0), t, k]
            for j, (q, q0, t, k) in enumerate(zip(d.joint_angles, d.preload, d.joint_torques,
                                                  d.stiffness_per_deg))]
    print(_table(["joint", "q [deg]", "q0 [deg]", "tau [N m]", "k [N m/deg]"], rows))
    print()
    rows = [[n, a, f, abs(f) / a if a > 1e-12 else float("nan")]
            for n, a, f in zip(d.contact_names, d.normal_forces, d.friction_forces)]
    print(_table(["contact", "N [N]", "F [N]", "|F|/N"], rows))
    print(f"\nobjective sum |tau_j| = {d.objective:.4f} N m; drive torque per motor "
          + ", ".join(f"M{i + 1} {t:.4f}" for i, t in enumerate(d.drive_torque))
          + f" N m (limit {s.robot.drive_torque_max:g})")
    print("sign convention: tau on the distal body, counter-clockwise; tau = k (q0 - q)")
    _print_drive_needs(drives)
    return 0


def _drive_needs(torque: tuple[float, ...], speed: float, fmu: Path | None) -> dict[str, Any]:
    """The drives' need with their losses, or why it could not be computed (no FMU)."""
    from fmus import BUILD_DIR

    from .drives import DRIVE_FMU, drive_needs
    path = fmu or BUILD_DIR / DRIVE_FMU
    if fmu is None and not path.is_file():
        return {"fmu": None, "note": f"{path} is not built (make fmus): the need above is the torque at the "
                                     "sprocket only, without the drive's losses"}
    return drive_needs(torque, speed, path)


def _print_drive_needs(drives: dict[str, Any]) -> None:
    if drives.get("fmu") is None:
        print(f"\ndrive losses: {drives['note']}")
        return
    print(f"\nEach drive crawling at {drives['speed_m_per_s']:g} m/s, with its losses ({drives['fmu']}):")
    rows = [[m["module"], m["load_Nm"], m["motor_friction_Nm"], m["gear_loss_Nm"], m["torque_Nm"], m["current_A"],
             m["voltage_V"], 100 * m["torque_margin"]] for m in drives["modules"]]
    print(_table(["module", "load [N m]", "friction", "gear loss", "need [N m]", "i [A]", "V", "margin %"], rows))
    m0 = drives["modules"][0]
    print(f"limits: tau_max {m0['tau_max_Nm']:g} N m (i_max {m0['i_max_A']:.3g} A), supply {m0['V_supply_V']:g} V")


# -- bend -----------------------------------------------------------------------------

@_guard
def _run_bend(ns: argparse.Namespace) -> int:
    from .sweep import bend_sweep
    s = _settings(ns)
    _outputs(ns, "plot", "rc_plot")
    sw = bend_sweep(s.robot, s.mu, s.inner_wall_radius, steps=s.steps, select_range=s.select_phi,
                    preload=s.preload, check=not ns.no_check)
    rc = None
    if ns.rc_sweep or ns.rc_plot:
        from .sweep import rc_sensitivity
        rc = rc_sensitivity(s.robot, s.mu, steps=s.steps, select_range=s.select_phi, preload=s.preload)
    if ns.plot:
        from .plots import plot_bend
        plot_bend(sw, ns.plot)
    if ns.rc_plot:
        from .plots import plot_rc_sensitivity
        plot_rc_sensitivity(cast("list[RcPoint]", rc), s.mu, ns.rc_plot)    # computed for rc_plot above
    for w in sw.warnings():
        print(f"warning: {w}", file=sys.stderr)
    if ns.json:
        _print_json({**sw.to_dict(), **({"rc_sensitivity": [p.to_dict() for p in rc]} if rc else {})})
        return 0
    lo, hi = (math.degrees(v) for v in sw.select_range)
    print(f"Circular-pipe sweep: D = {s.robot.pipe_diameter:g} m, Rc = {sw.inner_wall_radius:g} m "
          f"(inner wall), mu = {s.mu:g}, {len(sw.phi)} steps")
    print("joint angles q = " + ", ".join(f"{math.degrees(v):.2f}" for v in sw.joint_angles)
          + " deg; relaxed q0 = " + ", ".join(f"{math.degrees(v):.1f}" for v in sw.preload)
          + " deg; fold hinges " + ", ".join(f"{math.degrees(v):.1f}" for v in sw.hinge_angles)
          + " deg\n")
    stride = max(1, len(sw.phi) // 24)
    rows = [[f"{math.degrees(sw.phi[i]):.0f}", *(sw.stiffness[i] * math.pi / 180),
             sw.objective[i]] for i in range(0, len(sw.phi), stride)]
    print(_table(["phi [deg]", "k1", "k2", "k3", "k4", "sum|tau| [N m]"], rows))
    print("(k in N m/deg; negative: the relaxed angle makes the spring push the wrong way)\n")
    print(f"selected (max k_j over phi in [{lo:g}, {hi:g}] deg):")
    print(_table(["joint", "k [N m/deg]", "worst phi [deg]", "k exceeds it at"],
                 [[f"J{j + 1}", sw.selected_stiffness[j] * math.pi / 180,
                   f"{math.degrees(sw.worst_phi[j]):.0f}", _ranges(r)]
                  for j, r in enumerate(sw.exceed_ranges())]))
    from .sweep import QUADRANTS, elbow_of
    print("\nquadrants of the circle as 90 deg elbows: "
          + "; ".join(f"{lo:g}-{hi:g} deg {name}" for lo, hi, name in QUADRANTS))
    print("worst phi lies in: " + ", ".join(f"J{j + 1} {elbow_of(p)}" for j, p in enumerate(sw.worst_phi)))
    if sw.holds is not None:
        print(f"\nselected springs fixed: no equilibrium at phi = {_ranges(sw.failing_ranges())}")
        if sw.robust_torques is not None:
            print(f"one spring set for all phi in [{lo:g}, {hi:g}] deg: tau = "
                  + ", ".join(f"{t:.4f}" for t in sw.robust_torques) + " N m, k = "
                  + ", ".join(f"{k * math.pi / 180:.6f}" for k in cast(np.ndarray, sw.robust_stiffness))
                  + " N m/deg")
    if rc:
        print(f"\nthe selection against the inner-wall radius Rc (0.5 D .. 3 D), mu = {s.mu:g}:")
        print(_table(["Rc [m]", "robot spans [deg]", "k1", "k2", "k3", "k4", "note"],
                     [[p.inner_wall_radius, "-" if p.wrap is None else f"{math.degrees(p.wrap):.0f}",
                       *((p.selected_stiffness * math.pi / 180) if p.selected_stiffness is not None else ["-"] * 4),
                       ("ill-conditioned: " + ", ".join(p.ill_conditioned)) if p.ill_conditioned else
                       (p.note.split(";")[0][:60] if p.note else "")] for p in rc]))
    for f in (ns.plot, ns.rc_plot):
        if f:
            print(f"\nplot written to {f}")
    return 0


# -- elbow ---------------------------------------------------------------------------

@_guard
def _run_elbow(ns: argparse.Namespace) -> int:
    from .chain import HingeLoop
    from .elbow import DIRECTIONS, elbow_passage
    from .passage import elbow_free_passage
    from .vertical import vertical_design
    s = _settings(ns)
    _outputs(ns, "plot")
    k = _given_stiffness(ns)
    springs: tuple[np.ndarray | tuple[float, ...], tuple[float, ...]]
    if k is not None:
        springs, label = (k, s.preload), "given springs"
    else:
        vd = vertical_design(s.robot, s.mu, preload=s.preload, sharing=ns.sharing)
        springs, label = (vd.stiffness, vd.preload), f"vertical design at mu = {s.mu:g} ({ns.sharing} sharing)"
    hinge = HingeLoop(ns.hinge_stiffness, ns.hinge_torque_limit)
    directions = list(DIRECTIONS) if ns.direction == "all" else [ns.direction]
    passages = [elbow_passage(s.robot, s.mu, s.inner_wall_radius, direction=d, side=ns.side, step=ns.step,
                              springs=springs, design=not ns.no_design) for d in directions]
    given = (tuple(map(float, springs[0])), tuple(map(float, springs[1])))
    free = [elbow_free_passage(s.robot, s.mu, s.inner_wall_radius, given, direction=d, side=ns.side, step=ns.step,
                               hinge=hinge) for d in directions]
    if ns.plot:
        from .plots import plot_elbow
        plot_elbow(passages, ns.plot)
    if ns.json:
        _print_json({"case": "elbow passage", "springs": label,
                     "hinge_loop": {"stiffness_Nm_per_rad": hinge.stiffness, "torque_limit_Nm": hinge.torque_limit},
                     "passages": [{**p.to_dict(), "posture_solving": f.to_dict()} for p, f in zip(passages, free)]})
        return 0
    print(f"Quasi-static passage of a 90 deg elbow: D = {s.robot.pipe_diameter:g} m, Rc = {s.inner_wall_radius:g} m "
          f"(inner wall), mu = {s.mu:g}, M1/M3 on the {ns.side} wall, a position every {ns.step * 1000:g} mm")
    print(f"springs evaluated: {label}: k = " + ", ".join(f"{k * math.pi / 180:.5f}" for k in springs[0])
          + " N m/deg, q0 = " + ", ".join(f"{math.degrees(q):.1f}" for q in springs[1]) + " deg; fold hinges held "
          f"by position loops of {hinge.stiffness:g} N m/rad up to {hinge.torque_limit:g} N m\n")
    print(_table(["elbow", "model", "verdict", "mu needed", "at travel [m]", "off the walls there"],
                 [row for p, f in zip(passages, free) for row in _elbow_rows(p, f)]))
    print("(fixed posture, the paper's: every submodule on its wall, hinges at the wall fold; the smallest mu\n"
          " holding each position, its largest over the passage. posture solving: posture and forces solved\n"
          " together, contacts free to lift, the creeping robot passes where its tracks can carry it on with\n"
          " the wall's friction; the mu it needs there, or where it stalls. Travel of M1's leading end)")
    if not ns.no_design:
        print("\n" + _table(["elbow", "k1*", "k2*", "k3*", "k4*"],
                            [[p.direction, *(("-",) * 4 if p.passage is None else tuple(p.passage[0] * math.pi / 180))]
                             for p in passages]))
        print("(k*: one spring set holding the fixed posture at every position at mu [N m/deg], its relaxed angles "
              "in --json)")
    if ns.plot:
        print(f"\nplot written to {ns.plot}")
    return 0


def _elbow_rows(p: Any, f: Any) -> list[list[object]]:
    """The two models' rows of one elbow (fixed posture, posture solving)."""
    need = cast(np.ndarray, p.mu_needed_springs)     # springs given
    i = int(np.argmax(need))
    fixed = [p.direction, "fixed posture", "pass" if p.passes() else "stall",
             "none" if not math.isfinite(need[i]) else float(need[i]), f"{p.s[i] - p.s[0]:.2f}", "-"]
    d = f.to_dict()
    w = f.stall_index() if f.stall_index() is not None else f.worst_index()
    solved = "-" if d["mu_needed"] is None else d["mu_needed"]
    verdict = "pass" if d["passes"] else "stall"
    needed = solved if d["passes"] or d["mu_needed"] is not None else f"> {f.mu:g}"
    return [fixed, ["", "posture solving", verdict, needed, f"{f.s[w] - f.s[0]:.2f}",
                    ", ".join(f.lifted(w)) or "none"]]


# -- mu-lim ---------------------------------------------------------------------------

@_guard
def _run_mu_lim(ns: argparse.Namespace) -> int:
    from .friction import friction_limit, paper_springs_limit
    from .vertical import spring_moments
    s = _settings(ns)
    _outputs(ns, "plot")
    k = _given_stiffness(ns)
    torques = None if k is None else spring_moments(s.robot, k, s.preload)
    fl = friction_limit(s.robot, s.mu, torques=torques, mu_cap=s.mu_cap, inclination=s.gravity_angle)
    printed = paper_springs_limit(s.robot, s.mu_cap)
    if ns.plot:
        from .plots import plot_mu_lim
        plot_mu_lim(s, fl, ns.plot)
    if ns.json:
        _print_json({**fl.to_dict(), "paper_printed_springs": printed.to_dict()})
        return 0
    src = (f"springs designed for mu = {fl.design_mu:g}" if math.isfinite(fl.design_mu) else "given springs")
    print(f"Friction limit in the straight pipe: D = {s.robot.pipe_diameter:g} m, {s.where()}, "
          f"drive limit {s.robot.traction_max:g} N per module")
    rows = []
    for label, f in ((src, fl), ("the paper's printed moments", printed)):
        for point in (f.paper_model, f.submodules):
            rows.append([label, point.contacts, "none" if point.mu is None else point.mu,
                         *(point.ratios or ("-",) * 3), max(point.drive_use, default=math.nan)])
    print(_table(["springs", "contacts/module", "mu_lim", "F/N M1", "F/N M2", "F/N M3", "drive use"], rows))
    print(f"\nmu_lim (the paper's quantity: the smallest mu at which the springs hold, drive limit on, one "
          f"contact per module) = {'none' if fl.mu_lim is None else f'{fl.mu_lim:.4f}'}")
    if printed.mu_lim is None:
        print(f"the paper's printed moments are no equilibrium of the one-contact model (residual "
              f"{printed.paper_model.residual:.2g}, far above their rounding)")
    print(f"eq. (fric_opti) read literally (max normal forces, F <= {fl.mu_cap:g} x N): max F/N = "
          f"{fl.max_normal_mu:.4f}, the cap of that problem, not a property of the springs")
    if ns.plot:
        print(f"\nplot written to {ns.plot}")
    return 0


# -- report ---------------------------------------------------------------------------

@_guard
def _run_report(ns: argparse.Namespace) -> int:
    from .paper import MU_ACRYLIC
    from .report import write_report
    s = _settings(ns, {"mu": MU_ACRYLIC})     # the paper's design, at its acrylic pipe's mu unless told
    _outputs(ns, "out")
    path = write_report(s, ns.out)
    print(f"reproduction report written to {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `design` command group to `python -m cosim`."""
    design = subparsers.add_parser(
        "design", help="quasi-static spring design and friction limit (paper Sec. IV-V)",
        allow_abbrev=False,
        description="Quasi-static spring design of the COCrIP robot (paper Sections IV-V).")
    sub = design.add_subparsers(dest="design_command", metavar="SUBCOMMAND", required=True)
    common = _common_parser()
    stiff = dict(nargs=4, type=float, metavar=("K1", "K2", "K3", "K4"), default=None)

    v = sub.add_parser("vertical", parents=[common], allow_abbrev=False,
                       help="minimum-torque springs in a straight (vertical) pipe")
    _inclination_options(v)
    _design_option(v, "--contacts", "contacts", type=int,
                   help="contacts per module (1: the paper's model, default)")
    _preload_option(v)
    v.add_argument("--stiffness", **stiff,
                   help="check these springs [N m/deg] at --mu instead of designing")
    _design_option(v, "--crawl-speed", "crawl_speed", type=float,
                   help=f"crawl speed for the drives' losses [m/s] ({DEFAULT_CRAWL_SPEED:g}, a scenario's default)")
    v.add_argument("--drive-fmu", type=Path, default=None, metavar="FMU",
                   help="the drives' FMU, whose parameters give their losses (fmus/build/DriveMotor.fmu)")
    v.add_argument("--sharing", choices=SHARINGS, default=DEFAULT_SHARING,
                   help="traction split between the modules: 'equal' (what the co-simulation's identical "
                        "velocity-controlled drives do, default) or 'optimal' (the paper's LP picks it)")
    v.set_defaults(handler=_run_vertical)

    b = sub.add_parser("bend", parents=[common], allow_abbrev=False,
                       help="spring LP along the 360 deg circular pipe and the selection")
    _radius_option(b, f"inner-wall radius Rc of the circular pipe [m] ({DEFAULT_INNER_WALL_RADIUS:g})")
    _design_option(b, "--steps", "steps", type=int, help="positions phi (360)")
    _design_option(b, "--select-phi-deg", "select_phi_deg", type=float, nargs=2,
                   metavar=("LO", "HI"), help="phi range of the selection [deg] (0 150)")
    _preload_option(b)
    b.add_argument("--plot", metavar="FILE.png", default=None, help="draw k_j(phi)")
    b.add_argument("--no-check", action="store_true",
                   help="skip checking the selected springs at every phi")
    b.add_argument("--rc-sweep", action="store_true",
                   help="also the selection over the inner-wall radius Rc from 0.5 D to 3 D (the paper gives no Rc)")
    b.add_argument("--rc-plot", metavar="FILE.png", default=None, help="draw the selection against Rc")
    b.set_defaults(handler=_run_bend)

    e = sub.add_parser("elbow", parents=[common], allow_abbrev=False,
                       help="quasi-static passage of a real 90 deg elbow (straight-arc-straight)")
    _radius_option(e, f"inner-wall radius Rc of the elbow [m] ({DEFAULT_INNER_WALL_RADIUS:g})")
    _preload_option(e)
    e.add_argument("--direction", choices=("all", "v2h-up", "h2v-up", "v2h-down", "h2v-down"),
                   default="all", help="which elbow: vertical-to-horizontal or back, climbing or descending (all)")
    e.add_argument("--side", choices=("inner", "outer"), default="inner",
                   help="the wall M1 and M3 ride on (inner: the minimum-energy posture)")
    e.add_argument("--step", type=float, default=0.01, metavar="M", help="distance between positions [m] (0.01)")
    e.add_argument("--stiffness", **stiff,
                   help="evaluate these springs [N m/deg] (default: the vertical design at --mu)")
    e.add_argument("--sharing", choices=SHARINGS, default=DEFAULT_SHARING,
                   help="traction split of that default vertical design (equal, as the co-simulation's drives)")
    e.add_argument("--no-design", action="store_true",
                   help="skip the spring set holding the fixed posture at every position")
    e.add_argument("--hinge-stiffness", type=float, default=HINGE_LOOP_STIFFNESS, metavar="K",
                   help=f"fold hinges' position-loop stiffness [N m/rad] ({HINGE_LOOP_STIFFNESS:g}, HingeSEA's)")
    e.add_argument("--hinge-torque-limit", type=float, default=HINGE_TORQUE_LIMIT, metavar="T",
                   help=f"fold hinges' torque limit [N m] ({HINGE_TORQUE_LIMIT:g}, HingeSEA's)")
    e.add_argument("--plot", metavar="FILE.png", default=None, help="draw the friction need and moments")
    e.set_defaults(handler=_run_elbow)

    m = sub.add_parser("mu-lim", parents=[common], allow_abbrev=False,
                       help="friction limit of the vertical springs (paper mu_lim)")
    _design_option(m, "--mu-cap", "mu_cap", type=float,
                   help="friction bound of the paper's mu_lim problem (1.0: F <= N)")
    _inclination_options(m)
    _radius_option(m, f"inner-wall radius for the plot's bend sweeps [m] ({DEFAULT_INNER_WALL_RADIUS:g})")
    _preload_option(m, help="relaxed angles for --stiffness")
    m.add_argument("--stiffness", **stiff,
                   help="evaluate these springs [N m/deg] instead of the design at --mu")
    m.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw bend stiffness for mu and mu_lim, and mu_lim versus mu")
    m.set_defaults(handler=_run_mu_lim)

    r = sub.add_parser("report", parents=[common], allow_abbrev=False,
                       help="write the paper-reproduction report (markdown)")
    r.add_argument("--out", default="docs/paper-reproduction.md", metavar="FILE.md")
    r.set_defaults(handler=_run_report)
