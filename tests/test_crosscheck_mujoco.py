"""The MuJoCo cross-check (cosim.crosscheck): the spring convention of its joints, the
vertical hold against the quasi-static model, and the elbow runs."""
from __future__ import annotations

import argparse
import json
import math

import mujoco  # pinned in requirements.txt: a missing engine fails here, it is not skipped
import numpy as np
import pytest

from cosim.crosscheck import cli
from cosim.crosscheck import mujoco_check as mc
from cosim.crosscheck import mujoco_model as mm
from cosim.design import RobotParams, torque_from_stiffness

# MuJoCo's contacts are compliant: under the design loads the wheels sink about 4 um, which
# opens the zig-zag by about 1e-4 rad and lowers the spring moments, hence the normal
# forces, by about 0.05 %. That is the whole difference to the quasi-static model at
# MuJoCo's own traction split; 0.5 % allows ten times it.
AT_SPLIT_RTOL = 5e-3
# Against the equal-sharing design the split also counts: at the design mu M1 (the module
# with the least normal force per traction) reaches F = mu N first and sheds traction to
# M2 (about 32 / 36 / 32 %), and the tractions' moments about the joints (lever d/2) move
# the normal forces by about 1 %; 3 % bounds that.
EQUAL_SHARING_RTOL = 3e-2


def test_spring_joint_moment_is_k_times_q0_minus_q():
    # One body on a J-type hinge: k = 0.5 N m/rad relaxed at q0 = 0.1 rad, held at q = 0.3 rad:
    # the moment on the distal body is k (q0 - q) = -0.1 N m, i.e. clockwise about +z.
    k, q0, q, inertia = 0.5, 0.1, 0.3, 2e-3
    m = mujoco.MjModel.from_xml_string(mc.hinge_spring_mjcf(k, q0, q_ref=-0.4, inertia=inertia))
    d = mujoco.MjData(m)
    assert d.qpos[0] == pytest.approx(-0.4)       # ref: the start angle is the posture's q
    d.qpos[0] = q
    mujoco.mj_forward(m, d)
    assert d.qfrc_spring[0] == pytest.approx(k * (q0 - q), rel=1e-12)
    assert d.qacc[0] == pytest.approx(k * (q0 - q) / inertia, rel=1e-9)
    assert d.qacc[0] < 0


def test_robot_joints_carry_the_design_springs():
    params = RobotParams()
    design = mc.design_springs(params)
    spec = mc.robot_spec(params, design.stiffness, design.preload, mu=0.5, lead_y=0.0)
    sim = mc.RobotSim(spec, mc.PipeLayout(params.pipe_diameter, bottom=-1.0, top=0.1))
    m, d = sim.model, sim.data
    for j, name in enumerate(("J1", "J2", "J3", "J4")):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        q_start = d.qpos[m.jnt_qposadr[jid]]
        assert q_start == pytest.approx(design.joint_angles[j], abs=1e-12)
        assert d.qfrc_spring[m.jnt_dofadr[jid]] == pytest.approx(design.joint_torques[j], rel=1e-9)
        d.qpos[m.jnt_qposadr[jid]] = q_start + 0.05
        mujoco.mj_forward(m, d)
        tau = torque_from_stiffness(design.stiffness[j], q_start + 0.05, design.preload[j])
        assert d.qfrc_spring[m.jnt_dofadr[jid]] == pytest.approx(tau, rel=1e-9)
        d.qpos[m.jnt_qposadr[jid]] = q_start
        mujoco.mj_forward(m, d)


def test_arc_faces_follow_the_wall_circles():
    # Tangent faces touch their circle at the middle; their ends lie outside it by at most
    # R (1 / cos(half the face's angle) - 1).
    pipe = mc.PipeLayout(0.075, bottom=-0.5, inner_wall_radius=0.06, exit_length=0.5)
    half_angle = 0.5 / mm.ARC_FACES_PER_RAD
    for a, b, n in pipe.wall_faces()[4:]:
        radius = [np.hypot(p[0] + 0.06, p[1]) for p in (a, b, (a + b) / 2)]
        wall = 0.06 if radius[2] < 0.1 else 0.135
        assert radius[2] == pytest.approx(wall, abs=1e-12)
        assert 0 < radius[0] - wall <= wall * (1 / math.cos(half_angle) - 1)
        assert n @ ((a + b) / 2 - np.array([-0.06, 0.0])) * (1 if wall > 0.1 else -1) > 0   # into the solid
    # arc length is continuous into and out of the elbow
    assert pipe.s_of(np.array([0.0375, -1e-9])) == pytest.approx(0.0, abs=1e-6)
    assert pipe.s_of(np.array([-0.06 + 1e-9, 0.0975])) == pytest.approx(pipe.elbow_length, abs=1e-6)
    assert pipe.s_of(np.array([-0.07, 0.0975])) == pytest.approx(pipe.elbow_length + 0.01, abs=1e-9)


@pytest.fixture(scope="module")
def hold_design_mu() -> dict:
    return mc.vertical_hold(mc.DEFAULT_DESIGN_MU)


def test_vertical_hold_matches_the_quasi_static_forces(hold_design_mu):
    h = hold_design_mu
    assert h["holds"] and h["at_rest"]
    assert abs(h["slide_m"]) < 2e-3
    mj_N = np.array(h["mujoco"]["normal_N"])
    at = h["quasi_static_at_mujoco_split"]
    assert at["unique"] and at["residual_N"] < 1e-9
    np.testing.assert_allclose(mj_N, at["normal_N"], rtol=AT_SPLIT_RTOL)
    np.testing.assert_allclose(mj_N, h["quasi_static"]["normal_N"], rtol=EQUAL_SHARING_RTOL)
    # At rest the tractions carry the weight.
    assert h["mujoco"]["traction_total_N"] == pytest.approx(h["weight_N"], rel=1e-3)
    assert h["traction_total_rel_error"] == pytest.approx(0.0, abs=1e-3)


def test_traction_split_is_equal_while_no_contact_saturates():
    # At mu 1.0 no wheel reaches its friction limit: the identical velocity servos, all
    # creeping at the same speed, carry the same torque, as the equal-sharing design assumes.
    h = mc.vertical_hold(1.0)
    assert h["holds"]
    np.testing.assert_allclose(h["mujoco"]["traction_share"], 1 / 3, atol=5e-3)
    np.testing.assert_allclose(h["mujoco"]["normal_N"], h["quasi_static"]["normal_N"], rtol=AT_SPLIT_RTOL)


def test_slides_well_below_the_design_mu(hold_design_mu):
    qs_need = hold_design_mu["quasi_static"]["mu_needed_optimal"]
    h = mc.vertical_hold(0.3)
    assert 0.3 < qs_need                     # no traction split holds at 0.3
    assert not h["holds"]
    assert h["slide_m"] < -mc.SLIDE_LIMIT
    # sliding: every module's traction is at its friction limit
    np.testing.assert_allclose(h["mujoco"]["friction_use"], 1.0, rtol=2e-2)


@pytest.fixture(scope="module")
def elbow_runs() -> list[dict]:
    return [mc.elbow("v2h-up", rc, mu) for rc, mu in mc.ELBOW_CASES]


@pytest.mark.slow
def test_elbow_runs_give_a_pass_or_stall_answer(elbow_runs):
    for e in elbow_runs:
        assert e["outcome"] in ("passed", "stalled"), e
        assert e["max_penetration_m"] < 2e-3
        if e["passed"]:
            assert e["distance_m"] >= e["required_m"] and e["time_s"] <= e["time_limit_s"]
        else:
            assert e["distance_m"] < e["required_m"]


def test_elbow_is_easier_with_more_friction_and_a_gentler_bend(elbow_runs):
    passed = {(e["inner_wall_radius_m"], e["mu"]): e["passed"] for e in elbow_runs}
    for rc in (0.06, 0.09):
        assert passed[(rc, 0.9)] or not passed[(rc, 0.7)]
    for mu in (0.7, 0.9):
        assert passed[(0.09, mu)] or not passed[(0.06, mu)]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", allow_abbrev=False)
    cli.register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_cli_prints_json_of_the_experiments(capsys):
    ns = _parser().parse_args(["crosscheck", "mujoco", "--json", "--hold-mu", "0.5", "--elbow", "0.09:0.9",
                               "--no-threshold", "--no-fold-servo"])
    assert ns.handler(ns) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["mujoco_version"] == mujoco.__version__
    assert [h["mu"] for h in doc["vertical_hold"]] == [0.5]
    assert [(e["inner_wall_radius_m"], e["mu"]) for e in doc["elbow_v2h"]] == [(0.09, 0.9)]
    assert doc["elbow_v2h"][0]["outcome"] in ("passed", "stalled")
    assert "hold_mu_threshold" not in doc and "vertical_hold_fold_servo" not in doc
    text = cli.report(doc)
    assert "vertical hold" in text and "0.090" in text


@pytest.mark.parametrize("args", [["--elbow", "0.06"], ["--elbow", "x:0.7"], ["--hold-mu", "-1"]])
def test_cli_refuses_bad_input(args, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["crosscheck", "mujoco", *args])
    assert exc.value.code == 2
    assert "expected" in capsys.readouterr().err


def test_missing_engine_is_a_clear_error(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_mujoco(name, *a, **kw):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(mc.CrosscheckError, match="requirements.txt"):
        mc.require_mujoco()


def test_fold_servos_are_torque_limited_as_the_seas():
    from cosim.assembly import fmu_default

    params = RobotParams()
    design = mc.design_springs(params)
    spec = mc.robot_spec(params, design.stiffness, design.preload, mu=0.7, lead_y=0.0, fold="servo")
    sim = mc.RobotSim(spec, mc.PipeLayout(params.pipe_diameter, bottom=-1.0, top=0.1))
    tau = fmu_default("HingeSEA", "tau_max")
    assert len(sim.fold_act) == 6
    for a in sim.fold_act:
        assert sim.model.actuator_forcelimited[a] and list(sim.model.actuator_forcerange[a]) == [-tau, tau]
        assert sim.model.actuator_gainprm[a][0] == fmu_default("HingeSEA", "K_p_pos")


def test_the_h2v_elbow_turns_gravity_not_the_pipe():
    params = RobotParams()
    design = mc.design_springs(params)
    for g in mc.ELBOW_GRAVITY.values():
        spec = mc.robot_spec(params, design.stiffness, design.preload, mu=0.7, lead_y=0.0, gravity=g)
        pipe = mc.PipeLayout(params.pipe_diameter, bottom=-1.0, inner_wall_radius=0.06, exit_length=0.5)
        sim = mc.RobotSim(spec, pipe)
        assert list(sim.model.opt.gravity) == pytest.approx([params.gravity * g[0], params.gravity * g[1], 0.0])
    # h2v: the first leg (+y) lies level, the exit leg (-x) rises
    assert mc.ELBOW_GRAVITY["h2v-up"] == (1.0, 0.0)


def test_the_referee_asks_the_quick_maps_questions():
    cases, creep = mc.map_grid()
    assert creep == 0.0125 and len(cases) == 16
    assert {c[0] for c in cases} == {"v2h-up", "h2v-up"} and {c[1] for c in cases} == {0.06, 0.09}
    assert {c[2] for c in cases} == {1.0, 1.5} and {c[3] for c in cases} == {0.7, 0.9}
    k, _ = mc.map_springs(1.5)
    base, _ = mc.map_springs(1.0)
    assert k[0] == base[0] and k[1] == pytest.approx(1.5 * base[1]) and k[3] == base[3]


@pytest.mark.slow
def test_a_sharp_elbow_stalls_the_creeping_robot_in_mujoco_too():
    """v2h, Rc 0.06 m, the design's springs, mu 0.7, at the map's creep speed: MuJoCo, the
    posture-solving passage and the co-simulation (given as the map's point) all stall."""
    point = {"direction": "v2h-up", "Rc_m": 0.06, "spring_ratio": 1.0, "mu": 0.7, "speed_m_per_s": 0.0125,
             "dynamic": "stall"}
    m = mc.referee([("v2h-up", 0.06, 1.0, 0.7)], 0.0125, {"points": [point]}, workers=1)
    r = m["runs"][0]
    assert (r["mujoco"], r["quasi_static"], r["dynamic"]) == ("stall", "stall", "stall")
    assert r["max_penetration_m"] < 2e-3 and r["distance_m"] < r["required_m"]
    assert m["agreement_quasi_static"] == m["agreement_dynamic"] == 1.0


def test_cli_refuses_a_map_that_is_not_one(tmp_path, capsys):
    bad = tmp_path / "map.json"
    bad.write_text('{"agreement": 1}')
    ns = _parser().parse_args(["crosscheck", "mujoco", "--map", str(bad)])
    assert ns.handler(ns) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "points" in err[0]
