"""docs/paper-reproduction.md: the paper's numbers beside ours, with the reasons.

Deterministic output (no dates, no timings), so that regenerating it after a change
shows in the diff exactly which numbers moved.
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import cast

import numpy as np

from . import paper
from .config import Settings
from .errors import PostureError
from .friction import friction_limit, paper_springs_limit
from .geometry import bend_geometry, min_bend_radius
from .params import RobotParams
from .sweep import ILL_DEFLECTION, QUADRANTS, bend_sweep, elbow_of, rc_radii
from .vertical import vertical_design

_PER_DEG = math.pi / 180


def _dev(ours: float, theirs: float) -> str:
    return f"{100 * (ours - theirs) / theirs:+.1f} %"


def _f(v: float, digits: int = 4) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}f}"


def _ranges_deg(r: list[tuple[float, float]]) -> str:
    def one(a: float, b: float) -> str:
        a, b = math.degrees(a), math.degrees(b)
        return f"{a:.0f}-{b:.0f}" if a <= b else f"{a:.0f}-360, 0-{b:.0f}"
    return ", ".join(one(a, b) for a, b in r) or "none"


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


DESIGN_MUS = (0.4, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 1.0)


def _design_mu_dependence(P: RobotParams, mu: float) -> list[str]:
    """Our vertical torques against the paper's over the design mu, which the paper never
    states: how far they are from its printed values depends on it."""
    rows = []
    for m in DESIGN_MUS:
        tau = np.abs(vertical_design(P, m).joint_torques)
        rows.append([f"{m:g}" + (" (this report)" if m == mu else ""), ", ".join(f"{t:.4f}" for t in tau),
                     ", ".join(_dev(t, p) for t, p in zip(tau, paper.TORQUES_NM))])
    closest = min(DESIGN_MUS, key=lambda m: float(np.abs(np.abs(vertical_design(P, m).joint_torques)
                                                         - np.array(paper.TORQUES_NM)).sum()))
    return (["The paper does not state the mu its springs were designed for. Our torques over the design mu "
             "(the paper's experiments: acrylic 0.7, glossy paper 0.55):", ""]
            + _table(["design mu", "ours \\|tau\\| J1..J4 [N m]", "deviation from the paper"], rows)
            + [f"The sum of the deviations is smallest at mu = {closest:g}; no design mu reproduces the paper's "
               "values (their ratios to ours are not constant in mu), so the comparison below is made at the "
               f"report's mu = {mu:g} and is only one point of this table.", ""])


def _rc_straight_end_joint(P: RobotParams) -> float | None:
    """Bend radius at which J1 is straight (q = 0) in the bend posture, by bisection."""
    from .geometry import bend_posture

    def q1(rc: float) -> float:
        return float(bend_posture(P, rc).spring_angles[0])

    lo, hi = 0.05, 5.0
    try:
        if q1(lo) * q1(hi) > 0:
            return None
    except PostureError:
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if q1(mid) * q1(hi) > 0 else (mid, hi)
    return 0.5 * (lo + hi)


def _elbow_section(P: RobotParams, mu: float, rc: float, d) -> list[str]:
    """The quasi-static passage of real 90 deg elbows with the vertical springs."""
    from .elbow import DIRECTIONS, elbow_passage

    L = ["### A real 90 deg elbow (beyond the paper's circle)", "",
         f"The circle is not an elbow. `cosim design elbow` puts the robot into a straight leg, a quarter "
         f"circle of inner-wall radius Rc = {rc:g} m and a straight leg, every submodule on its wall and the fold "
         "hinges following it (quasistatic.md, section 2), and solves the LP at every 10 mm of travel: the "
         f"friction the vertical springs designed above (mu = {mu:g}) need there, and one spring set that holds "
         f"at every position at mu = {mu:g} (one LP in k and k q0, not the tau / deflection rule).", ""]
    rows, worst = [], {}
    for name in DIRECTIONS:
        ep = elbow_passage(P, mu, rc, direction=name, springs=(d.stiffness, d.preload))
        need, holds = cast(np.ndarray, ep.mu_needed_springs), cast(np.ndarray, ep.holds)   # springs given
        i = int(np.argmax(need))
        worst[name] = need[i]
        k = "no single set" if ep.passage is None else ", ".join(_f(v * math.pi / 180, 4) for v in ep.passage[0])
        q0 = "-" if ep.passage is None else ", ".join(f"{math.degrees(v):.0f}" for v in ep.passage[1])
        rows.append([name, "yes" if holds[0] else "no", "yes" if holds[-1] else "no",
                     "none" if not math.isfinite(need[i]) else _f(float(need[i]), 3),
                     f"{ep.s[i] - ep.s[0]:.2f}" + ("" if ep.in_elbow[i] else " (not in the arc)"), k, q0])
    L += _table(["elbow (M1 leading)", "hold in the first leg", "in the last leg", "largest mu needed",
                 "at travel [m]", "passage springs k [N m/deg]", "their q0 [deg]"], rows)
    hardest = max(worst, key=lambda n: worst[n])
    L += ["", f"With M1 leading, the climbing springs do not hold a descent (the legs heading down). The hardest "
          f"elbow is {hardest}" + (" (no mu is enough)" if not math.isfinite(worst[hardest]) else "")
          + ("; it is the case the paper's springs could not address." if hardest == "h2v-up" else ".")
          + " A spring set for the whole passage exists wherever the last two columns are filled; its relaxed "
          "angles reach the 180 deg bound (a spring preloaded by half a turn). The dynamic co-simulation and "
          "MuJoCo pass elbows this model says the springs cannot hold: the robot lifts M2 off the outer wall "
          "in the arc, a posture this fixed wall-following model does not have (docs/cosim.md, the elbow map).", ""]
    return L


def build_report(s: Settings) -> str:
    """The reproduction report for settings `s` (paper defaults unless overridden)."""
    P = s.robot
    mu = s.mu
    L: list[str] = []
    add = L.append
    add("# Paper reproduction: quasi-static spring design (COCrIP, Sections IV-V)")
    add("")
    add("Generated by `python -m cosim design report` (`make reproduce`); do not edit by "
        "hand. The equations are derived in [quasistatic.md](quasistatic.md). No constant "
        "was tuned to approach a paper value: every input is Table I or a stated default.")
    add("")
    add(f"Inputs: module {P.module_mass:g} kg, link {P.link_mass:g} kg, module length "
        f"{P.module_length:g} m, module diameter d = {P.module_diameter:g} m, link length "
        f"L = {P.link_length:g} m, pipe D = {P.pipe_diameter:g} m, tau_max = "
        f"{P.drive_torque_max:g} N m ({P.drives_per_module} drives per module on a "
        f"{P.sprocket_radius:g} m sprocket: traction limit {P.traction_max:g} N per module), "
        f"g = {P.gravity:g} m/s^2, mu = {mu:g}, fold hinges {P.submodules - 1} per module "
        f"limited to {math.degrees(P.hinge_limit):g} deg.")
    add("")

    # -- straight pipe -------------------------------------------------------------
    d = vertical_design(P, mu, inclination=s.inclination, contacts=1, preload=s.preload)
    add("## 1. Vertical straight pipe")
    add("")
    add("### Posture (paper eq. vert_theta)")
    add("")
    L += _table(["quantity", "paper", "ours", "deviation", "explanation"], [
        ["theta1 [deg]", f"{paper.THETA1_DEG:g}", _f(math.degrees(d.theta1), 2),
         _dev(math.degrees(d.theta1), paper.THETA1_DEG), "the paper rounds to whole degrees"],
        ["theta2 [deg]", f"{paper.THETA2_DEG:g}", _f(math.degrees(d.theta2), 2),
         _dev(math.degrees(d.theta2), paper.THETA2_DEG), "the paper rounds to whole degrees"],
    ])
    add("### Joint torques and stiffness (spring LP, one contact per module as in the paper)")
    add("")
    rows = []
    for j in range(4):
        t, k = abs(d.joint_torques[j]), d.stiffness_per_deg[j]
        rows.append([f"J{j + 1}", f"{paper.TORQUES_NM[j]:.4f}", _f(t),
                     _dev(t, paper.TORQUES_NM[j]), f"{paper.STIFFNESS_NM_PER_DEG[j]:.4f}",
                     _f(k), _dev(k, paper.STIFFNESS_NM_PER_DEG[j]),
                     _f(math.degrees(d.preload[j] - d.joint_angles[j]), 2)])
    L += _table(["joint", "paper tau [N m]", "ours \\|tau\\| [N m]", "deviation",
                 "paper k [N m/deg]", "ours k [N m/deg]", "deviation",
                 "our deflection q0 - q [deg]"], rows)
    ratio = np.abs(d.joint_torques) / np.array(paper.TORQUES_NM)
    tau_ours = np.abs(np.array(d.joint_torques))
    scale = float(tau_ours @ np.array(paper.TORQUES_NM) / (tau_ours @ tau_ours))
    defl = [paper.TORQUES_NM[j] / paper.STIFFNESS_NM_PER_DEG[j] for j in range(4)]
    add(f"Our LP solution: N = {', '.join(_f(v) for v in d.normal_forces)} N and F = "
        f"{', '.join(_f(v) for v in d.friction_forces)} N on M1, M2, M3: every module is on "
        f"its friction limit F = mu N, sum F equals the weight {P.total_mass * P.gravity:.4f} N, "
        f"objective sum |tau| = {d.objective:.4f} N m. The drives need "
        f"{max(d.drive_torque):.4f} N m of their {P.drive_torque_max:g} N m.")
    add("")
    L += _design_mu_dependence(P, mu)
    add("**Why the torques differ.**")
    add("")
    order_ours = " > ".join(f"tau{j + 1}" for j in np.argsort(-tau_ours))
    order_paper = " > ".join(f"tau{j + 1}" for j in np.argsort(-np.array(paper.TORQUES_NM)))
    same = ("with the same order (" + order_ours + ")" if order_ours == order_paper else
            f"ordered {order_ours} (paper: {order_paper})")
    add(f"- Our torques are {ratio.min():.3f}-{ratio.max():.3f} of the paper's, {same}. "
        "Every body of our solution balances to rounding (tests/test_design_statics.py "
        "checks each body from the geometry, independent of the matrix assembly).")
    y_fixed = paper.printed_lp(P, mu, fix_mj2=True, fix_mj3=True)
    y_print = paper.printed_lp(P, mu, fix_mj2=False, fix_mj3=False)
    y_mj3 = paper.printed_lp(P, mu, fix_mj2=False, fix_mj3=True)
    add("- The paper's printed straight-pipe equations, solved by the same LP: as printed "
        f"tau = {', '.join(_f(v) for v in y_print[6:])} N m; with the MJ3 typo fixed "
        f"{', '.join(_f(v) for v in y_mj3[6:])}; with MJ3 and MJ2 fixed "
        f"{', '.join(_f(v) for v in y_fixed[6:])}"
        + (", which is our result" if np.allclose(y_fixed[6:], tau_ours, atol=1e-8) else
           ", which differs from our result (inclined pipe: the printed equations hold for "
           "vertical gravity only)")
        + ". So the printed equations do not produce the published torques either; see "
        "quasistatic.md for the two corrections.")
    add(f"- With the published torques fixed, our single-contact equilibrium has no "
        f"solution: the least-squares residual of its 7 equations in the 6 contact forces is "
        f"{paper_springs_limit(s.robot, s.mu_cap).paper_model.residual:.2e} (N or N m), far above rounding. "
        "The published torques are not an equilibrium of the Table I robot in the paper's single-contact "
        "model.")
    add(f"- When every module sits on F = mu N the LP is linear in the loads, so scaling all "
        f"weights by {scale:.2f} would scale our torques onto the paper's within "
        f"{100 * np.abs(scale * tau_ours / np.array(paper.TORQUES_NM) - 1).max():.0f} %. "
        "No Table I quantity explains such a factor (the robot would weigh "
        f"{scale * P.total_mass:.2f} kg instead of {P.total_mass:.2f} kg); we keep Table I. "
        "The cause of the paper's values cannot be identified from the text.")
    add("- Stiffness: the paper's own k equal its tau divided by "
        + ", ".join(f"{v:.1f}" for v in defl)
        + " deg (J1..J4; two-digit k), i.e. 90 deg - theta2 = 24.62 deg at J1/J4 and "
        "theta2 = 65.38 deg at J2/J3. That is the deflection of springs relaxed with the "
        "link coaxial with M1/M3 (J1, J4) and perpendicular to M2 (J2, J3); in the paper's "
        "absolute link angles: J1 theta1 - 90, J2 180 - theta1, J3 theta2, J4 90 - theta2. "
        "We use the same relaxed angles (springs.PAPER_PRELOAD), so our k deviate exactly "
        "as our torques do. Both directions agree with the torque signs our LP finds.")
    add("")

    # -- bend ----------------------------------------------------------------------
    add("## 2. Circular pipe (withheld in the paper)")
    add("")
    rc = s.bend_radius
    geo = bend_geometry(P, rc)
    sw = bend_sweep(P, mu, rc, steps=s.steps, select_range=s.select_phi, preload=s.preload)
    lo, hi = (math.degrees(v) for v in sw.select_range)
    add(f"The paper gives no bend radius. Its experiments bound it: one 40 deg hinge per "
        f"module failed in its sharp 90 deg elbow, two 35 deg hinges passed. With tangent "
        f"submodules (quasistatic.md) that puts the inner-wall radius between "
        f"{min_bend_radius(P):.3f} m and "
        f"{min_bend_radius(replace(P, submodules=2, hinge_limit=math.radians(40))):.3f} m; "
        f"we use Rc = {rc:g} m (inner wall; centre line {rc + P.pipe_diameter / 2:.4f} m). "
        f"The robot then wraps {math.degrees(geo['span']):.0f} deg of the circle, so a "
        "position phi is not one elbow: phi is where M2's centre is (0: right side, "
        "climbing; 90: top; 180: descending; 270: bottom), M1 leads counter-clockwise.")
    add("")
    add(f"Posture: joint angles q = {', '.join(_f(math.degrees(v), 2) for v in sw.joint_angles)}"
        f" deg (straight pipe: +-24.62), fold hinges "
        f"{', '.join(_f(math.degrees(v), 1) for v in sw.hinge_angles)} deg, relaxed angles "
        f"{', '.join(_f(math.degrees(v), 0) for v in sw.preload)} deg.")
    add("")
    add(f"### Selected stiffness (paper's rule: max k_j(phi) over phi in [{lo:g}, {hi:g}] deg)")
    add("")
    exceed = sw.exceed_ranges()
    L += _table(["joint", "paper k [N m/deg]", "ours k [N m/deg]", "worst phi [deg]",
                 "tau there [N m]", "k above the selection at phi [deg]"],
                [[f"J{j + 1}", "withheld", _f(sw.selected_stiffness[j] * _PER_DEG, 5),
                  f"{math.degrees(sw.worst_phi[j]):.0f}",
                  _f(sw.joint_torques[int(np.argmin(np.abs(sw.phi - sw.worst_phi[j]))), j]),
                  _ranges_deg(exceed[j])] for j in range(4)])
    neg = [j + 1 for j in range(4) if np.any(sw.stiffness[:, j] < -1e-12)]
    steep = sw.steepest()
    j_st = int(np.argmax([abs(v) for _, v in steep]))
    over = "; ".join(f"J{j + 1} at phi = {_ranges_deg(r)} deg" for j, r in enumerate(exceed) if r)
    add("- Range of the stiffness rise (withheld in the paper). We read the paper's 'sudden "
        "increase ... that these values could not address' as the phi where a k_j(phi) "
        "rises above its selected value: " + (over or "nowhere") + ". The posture is the "
        "same at every phi (rotated), so the deflections q0 - q are constant and k_j(phi) "
        "follows tau_j(phi); it has no jump here. The steepest change of a spring moment is "
        f"{abs(steep[j_st][1]) * _PER_DEG * 1e3:.2f} mN m per deg (tau{j_st + 1} at "
        f"phi = {math.degrees(steep[j_st][0]):.1f} deg). The robot is symmetric, so "
        "k1(phi) = k4(180 - phi) and k2(phi) = k3(180 - phi); with the selection range "
        "[0, 150] deg not symmetric about 90 deg, J4's rise past 150 deg (the mirror image "
        "of J1's peak at 0 deg) is what the range cuts off.")
    if neg:
        add(f"- k of J{', J'.join(map(str, neg))} turns negative over part of the circle: "
            "there the equilibrium needs the spring moment in the other direction than a "
            "spring relaxed at that q0 gives. The minimum-torque spring moment changes sign "
            "with phi, which no passive spring can follow.")
    fails = sw.failing_ranges()
    if fails and len(fails) == 1 and np.all(~cast(np.ndarray, sw.holds)):
        add("- The selected springs, fixed, admit no equilibrium at any phi of the circle")
    elif fails:
        add(f"- The selected springs, fixed, admit no equilibrium at phi = "
            f"{_ranges_deg(fails)} deg")
    else:
        add("- The selected springs, fixed, admit an equilibrium at every phi")
    add("  (check: fixed-spring feasibility LP at every phi, mu as above). A spring set "
        "stiffer than needed at one phi is not safe at another: with unilateral contacts, "
        "moments in the wrong proportion lift a submodule off the wall.")
    if sw.robust_torques is not None:
        add(f"- One spring set that holds at every phi in [{lo:g}, {hi:g}] deg (smallest "
            "sum |tau|, lp.robust_spring_lp): tau = "
            f"{', '.join(_f(v) for v in sw.robust_torques)} N m, k = "
            f"{', '.join(_f(v * _PER_DEG, 5) for v in cast(np.ndarray, sw.robust_stiffness))} N m/deg with the "
            "relaxed angles above (negative k: those joints need a relaxed angle on the "
            "other side of q, e.g. --preload-deg -90 -90 -90 -90).")
    add("")
    add("### Which elbow a position phi stands for")
    add("")
    add("The paper: each quadrant of the circle \"represents one of the possible configurations of a 90 deg "
        "elbow\". With the robot travelling counter-clockwise (M1 leading, on the inner wall of a left turn) "
        "and phi the polar angle of M2's centre, the quadrants are: "
        + "; ".join(f"{lo:g}-{hi:g} deg {name}" for lo, hi, name in QUADRANTS) + ". The paper selects its "
        "springs over phi = 0-150 deg and finds they cannot address the horizontal-to-vertically-upward "
        "elbow: in this mapping that is the quadrant 270-360 deg, outside the selection range, which is "
        "consistent with the paper's account. The worst phi of our selection lies in: "
        + ", ".join(f"J{j + 1} {elbow_of(p)}" for j, p in enumerate(sw.worst_phi)) + ". The robot spans "
        f"{math.degrees(bend_geometry(P, rc)['span']):.0f} deg of the circle at Rc = {rc:g} m, so no position "
        "of this model is one 90 deg elbow: the circle stands for a pipe bent through a full turn "
        "(the real elbow passage is a different question: a straight-arc-straight pipe).")
    add("")
    add("### Sensitivity to the bend radius")
    add("")
    add(f"The selection over Rc from 0.5 D to 3 D (D = {P.pipe_diameter:g} m). Ill-conditioned: a joint whose "
        f"deflection q0 - q is below {math.degrees(ILL_DEFLECTION):g} deg, where k = tau / (q0 - q) reflects "
        "the relaxed angle more than the robot (`design bend` warns).")
    add("")
    rows, steepest = [], []
    for r in rc_radii(P):
        r = round(float(r), 6)
        try:
            g = bend_geometry(P, r)
            w = bend_sweep(P, mu, r, steps=s.steps, select_range=s.select_phi,
                           preload=s.preload)
        except PostureError as exc:
            rows.append([f"{r:g}", "-", "-", "-", "-", "-", "-", str(exc).split(";")[0]])
            continue
        st = w.steepest()
        j_st = int(np.argmax([abs(v) for _, v in st]))
        steepest.append((abs(st[j_st][1]) * _PER_DEG, r, j_st, st[j_st][0]))
        rise = "; ".join(f"J{j + 1} {_ranges_deg(x)}" for j, x in enumerate(w.exceed_ranges())
                         if x) or "none"
        rows.append([f"{r:g}", f"{math.degrees(g['span']):.0f}",
                     ", ".join(_f(math.degrees(v), 1) for v in w.joint_angles),
                     ", ".join(_f(v * _PER_DEG, 4) for v in w.selected_stiffness),
                     ", ".join(w.ill_conditioned()) or "-",
                     rise, _ranges_deg(w.failing_ranges()),
                     ", ".join(_f(v, 3) for v in w.robust_torques)
                     if w.robust_torques is not None else "none"])
    L += _table(["Rc [m]", "span [deg]", "q J1..J4 [deg]", "selected k [N m/deg]", "ill-conditioned",
                 "k above selection at phi [deg]", "selected fail at phi [deg]",
                 "robust tau [N m]"], rows)
    rc0 = _rc_straight_end_joint(P)
    if rc0 is not None:
        add(f"Where q of J1/J4 comes close to its relaxed angle 0 (q = 0 at Rc = {rc0:.4f} m), "
            "the deflection vanishes and k = tau/(q0 - q) grows without bound: the paper's "
            "relaxed-straight convention for J1/J4 does not carry over to tight bends.")
    if steepest:
        v, r, j, ph = max(steepest)
        add(f"The steepest change of a spring moment over these radii is "
            f"{v * 1e3:.2f} mN m per deg (Rc = {r:g} m, tau{j + 1} near phi = "
            f"{math.degrees(ph):.0f} deg), where the LP's optimal vertex changes within a few "
            "degrees: the closest our model comes to a sudden rise.")
    add("")

    L += _elbow_section(P, mu, rc, d)

    # -- friction limit ------------------------------------------------------------
    add("## 3. Friction limit of the vertical springs (withheld in the paper)")
    add("")
    fl = friction_limit(P, mu, design=d, mu_cap=s.mu_cap, inclination=s.inclination)
    flp = paper_springs_limit(P, s.mu_cap)
    rows = []
    for label, f in ((f"ours, designed at mu = {mu:g}", fl), ("the paper's printed moments", flp)):
        for point in (f.paper_model, f.submodules):
            rows.append([label, str(point.contacts), "no equilibrium" if point.mu is None else _f(point.mu),
                         ", ".join(_f(v, 3) for v in point.ratios) or "-",
                         _f(max(point.drive_use), 3) if point.drive_use else "-"])
    L += _table(["springs", "contacts per module", "mu_lim (smallest mu that holds)", "F/N M1, M2, M3 there",
                 f"largest drive use (of {P.traction_max:g} N)"], rows)
    add("- mu_lim as the paper defines it in words (Section IV-B): the smallest mu on which the robot "
        "climbs with the springs of the LP without slipping, the drive saturation a constraint. In the "
        "paper's own design model (one contact per module) the springs fixed leave 7 balances for 6 "
        f"contact forces, so springs from the same LP hold down to their design mu exactly: mu_lim = "
        f"{fl.mu_lim:.3f} for the design mu = {mu:g}, every module at F/N = mu. Minimum-torque springs "
        "have no friction margin: if they held at some mu' < mu, the LP at mu' would reach their sum "
        "|tau|, yet its optimum grows strictly as mu falls (tests/test_design_lp.py). The drives are far "
        f"from their limit ({100 * max(fl.paper_model.drive_use):.1f} % at most): friction, not the motors, "
        "is the limit, so the paper's claim that its springs climb for mu_lim < mu < 1 \"by exploiting "
        "the driving motor torques\" does not follow from its model.")
    add(f"- The paper's printed moments are no equilibrium of that model at any mu: the least-squares "
        f"residual of the balances is {flp.paper_model.residual:.2g} (N or N m), far above their rounding to "
        "0.1 mN m. With the foldable module's "
        f"{P.submodules} contacts (a free centre of pressure per module) they hold down to mu = "
        f"{flp.submodules.mu:.3f}: a margin comes only from springs stiffer than the minimum. The paper's "
        f"glossy-paper climb (mu = {paper.MU_GLOSSY:g}) could be explained that way, not by its mu_lim "
        "argument.")
    margins = []
    for D in (0.065, 0.075, 0.1):
        pd = replace(P, pipe_diameter=D)
        margins.append((D, friction_limit(pd, mu, mu_cap=s.mu_cap, inclination=s.inclination).submodules.mu))
    add(f"- Designed with one contact and checked with {P.submodules}, a small margin can appear: "
        + ", ".join(f"D = {D:g} m: {m:.3f}" for D, m in margins) + ".")
    add(f"- Eq. (fric_opti) read literally (maximize the normal forces with F <= {s.mu_cap:g} x N, then "
        f"max F/N) gives {fl.max_normal_mu:.3f} with {P.submodules} contacts per module: the maximization "
        "pushes contacts onto the cap, so it reports the cap of the problem, not the robot; with one "
        "contact per module there is nothing to maximize. It is reported as `max_normal_reading`, not as "
        "mu_lim.")
    add("")
    add("## 4. Summary")
    add("")
    add("- theta1/theta2: reproduced (the paper rounds).")
    add(f"- Vertical torques and stiffness: ours are {ratio.min():.2f}-{ratio.max():.2f} of "
        "the paper's; the paper's printed equations contain two errors (MJ2 sign, MJ3 typo) "
        "and, corrected, give our values; the published torques are not an equilibrium of "
        "the Table I robot.")
    if fails and np.all(~cast(np.ndarray, sw.holds)):
        verdict = "a spring set that our model cannot balance at any phi"
    elif fails:
        verdict = f"a spring set that fails at phi = {_ranges_deg(fails)} deg"
    else:
        verdict = "a spring set that holds at every phi"
    add(f"- Bend springs (Rc = {rc:g} m): computed (section 2). The paper's max-over-phi "
        f"selection yields {verdict}; "
        + ("a joint selection over the range (robust LP) exists."
           if sw.robust_torques is not None else "no single spring set holds over the range."))
    add(f"- Friction limit: mu_lim = {fl.mu_lim:.3f}, the design mu (the paper withholds its value); the "
        "paper's printed moments are no equilibrium of its one-contact model and hold down to mu = "
        f"{flp.submodules.mu:.3f} with {P.submodules} contacts per module.")
    add("")
    return "\n".join(L)


def write_report(s: Settings, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_report(s), encoding="utf-8")
    return path
