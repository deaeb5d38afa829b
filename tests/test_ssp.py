"""SSP 1.0 export: the scenario's system with the robot and the gait as FMUs, read by FMPy,
run in libcosim and in our own master, against our run of the scenario itself."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu

from cosim.assembly import build
from cosim.master import Master, read_results
from cosim.run import run_scenario
from cosim.scenario import ScenarioError, load
from cosim.ssp.export import NS, export_ssp, system_of
from cosim.ssp.importer import SspError, load_ssp

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "vertical_acrylic"


@pytest.fixture(scope="module")
def ssp(tmp_path_factory) -> Path:
    return export_ssp(load(SCENARIO), tmp_path_factory.mktemp("ssp") / f"{SCENARIO}.ssp")


def libcosim_travel(path: Path, stop_s: float, step_ns: int) -> float:
    """robot.ref.s at the stop time minus at the start, run by libcosim (libcosimpy)."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    try:
        ex = CosimExecution.from_ssp_file(str(path), step_ns)
    except AssertionError:
        pytest.fail(f"libcosim refused the SSP: {get_last_error_message()}")
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    robot = ex.slave_index_from_instance_name("robot")
    vr = next(v.reference for v in ex.slave_variables(robot) if v.name.decode() == "ref.s")
    ex.step(1)
    s0 = obs.last_real_values(robot, [vr])[0]
    assert ex.simulate_until(int(round(stop_s * 1e9)))
    return obs.last_real_values(robot, [vr])[0] - s0


def test_the_ssp_parses_in_fmpy_and_its_fmus_validate(ssp: Path, tmp_path: Path) -> None:
    sd = read_ssd(str(ssp))   # validated against the SSP 1.0 schemas, its .ssv files too
    names = {e.name for e in sd.system.elements}
    assert {"robot", "gait", "drive_M1L", "roll_M3"} <= names and len(names) == 11
    robot = next(e for e in sd.system.elements if e.name == "robot")
    assert {c.name for c in robot.connectors} >= {"ref.s", "M1.left.v_track", "M1.left.tau_load"}
    with zipfile.ZipFile(ssp) as z:
        z.extractall(tmp_path)
    for fmu in ("RobotInPipe", "Gait"):
        assert validate_fmu(str(tmp_path / "resources" / f"{fmu}.fmu")) == []


def test_connectors_carry_units_and_the_ssv_the_scenarios_values(ssp: Path) -> None:
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        drive = ET.fromstring(z.read("resources/drive_M1L.ssv"))
        robot = ET.fromstring(z.read("resources/robot.ssv"))
    comp = root.find("ssd:System/ssd:Elements/ssd:Component[@name='robot']", NS)
    unit = comp.find("ssd:Connectors/ssd:Connector[@name='M1.left.tau_load']/ssc:Real", NS).get("unit")
    assert unit == "N.m"
    assert root.find("ssd:Units/ssc:Unit[@name='N.m']/ssc:BaseUnit", NS).attrib == {"kg": "1", "m": "2", "s": "-2"}
    asm = build(load(SCENARIO))
    values = {p.get("name"): float(p[0].get("value")) for p in drive.iter(f"{{{NS['ssv']}}}Parameter")}
    assert values == {k: float(v) for k, v in next(f for f in asm.fmus if f.name == "drive_M1L").parameters.items()}
    k = {p.get("name"): float(p[0].get("value")) for p in robot.iter(f"{{{NS['ssv']}}}Parameter")}
    assert [k[f"J{j}.k"] for j in range(1, 5)] == list(asm.springs.stiffness)


def test_the_ssp_runs_in_libcosim_within_2_percent_of_our_run_and_in_our_master(ssp: Path, tmp_path: Path) -> None:
    scn = load(SCENARIO)
    ours = run_scenario(scn, tmp_path / "ours", tqdm=False, plots=False)["distance_m"]
    theirs = libcosim_travel(ssp, scn.duration_s, scn.step_ns)
    assert ours > 1.0   # it climbed its metre
    assert abs(theirs - ours) <= 0.02 * ours
    # Our master on the same file: two masters, the same FMUs and the same Jacobi scheme.
    system = load_ssp(ssp, tmp_path / "ssp")
    with system.master() as sim:
        sim.run(int(round(system.stop_s * 1e9)), out_dir=tmp_path / "imported")
    s = read_results(tmp_path / "imported")["robot.ref.s"]
    assert s[-1] - s[0] == pytest.approx(theirs, rel=1e-4)


def test_the_robot_fmu_computes_what_the_robot_component_does() -> None:
    elements, _ = system_of(load(SCENARIO))
    fmu = elements[0].component
    robot = build(load(SCENARIO)).robot
    inputs = np.zeros(len(robot.inputs))
    inputs[[k for k, p in enumerate(robot.inputs) if p.name.endswith(".v_track")]] = 0.2
    sims = []
    for comp in (fmu, robot):
        sim = Master([comp], fixed_inputs={f"robot.{p.name}": float(v) for p, v in zip(robot.inputs, inputs)})
        with sim:
            sims.append(sim.run(200_000_000).data)
    (a, b), names = sims, [f"robot.{p.name}" for p in robot.outputs]
    for n in ("robot.ref.s", "robot.ref.y", "robot.M1.left.tau_load"):
        assert n in names
    worst = max(float(np.max(np.abs(a[n] - b[n]) / (1e-9 + np.max(np.abs(b[n]))))) for n in names)
    assert worst < 1e-9   # the same CasADi block, compiled with other flags (1.8e-12 measured)
    assert a["robot.ref.s"][-1] - a["robot.ref.s"][0] > 0.02   # it moved


def test_a_pipe_with_an_elbow_is_refused_naming_why() -> None:
    with pytest.raises(ScenarioError, match="needs a uniform straight pipe .* elbows need the wall queries in C"):
        system_of(load("elbow90_v2h"))


@pytest.mark.parametrize("args, expect", [
    (["export", SCENARIO, "-o", "x.zip"], "an SSP file's name ends in .ssp"),
    (["export", "elbow90_v2h", "-o", "x.ssp"], "needs a uniform straight pipe"),
    (["import", "not.ssp", "--out", "o"], "not.ssp is not an SSP file"),
    (["import", "not.ssp", "--out", "o", "--stop", "inf"], "--stop inf: must be a positive finite number"),
    (["import", "not.ssp", "--out", "o", "--step-ms", "inf"], "--step-ms inf: must be a positive finite number"),
])
def test_the_cli_refuses_bad_input_in_one_line(tmp_path: Path, args, expect) -> None:
    (tmp_path / "not.ssp").write_text("plain text")
    proc = subprocess.run([sys.executable, "-m", "cosim", "ssp", *args], cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert expect in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_an_imported_ssp_with_an_unknown_parameter_is_refused(ssp: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/drive_M1L.ssv":
                data = data.replace(b'name="solver_max_step"', b'name="solver_max_stp"')
            dst.writestr(item, data)
    with pytest.raises(SspError, match="component 'drive_M1L': .*unknown parameter 'solver_max_stp'"):
        load_ssp(broken, tmp_path / "work")


def _edited(ssp: Path, out: Path, member: str, old: bytes | None, new: bytes = b"") -> Path:
    """A copy of ssp with old replaced by new in one member (old None: the member left out)."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename == member and old is None:
                continue
            data = src.read(item)
            if item.filename == member:
                assert old in data, (member, old)
                data = data.replace(old, new, 1)
            dst.writestr(item, data)
    return out


SSD = "SystemStructure.ssd"


@pytest.mark.parametrize("member, old, new, expect", [
    (SSD, b'baseStepSize="0.001000000"', b'baseStepSize="abc"', "baseStepSize='abc': must be a finite number"),
    (SSD, b'baseStepSize="0.001000000"', b'baseStepSize="nan"', "baseStepSize='nan': must be a finite number"),
    (SSD, b'stopTime="3.0"', b'stopTime="-1"', "stopTime='-1': must be a finite number of seconds, >= 0"),
    (SSD, b'startTime="0" stopTime="3.0"', b'startTime="5" stopTime="3"', "stopTime=3 is not after startTime=5"),
    (SSD, b'name="drive_M1L"', b'name="x/../y/ESCAPED"', "component name 'x/../y/ESCAPED' must be non-empty, without"),
    (SSD, b'unit="rad/s"', b'unit="m"', "connector 'M1.roll.w': unit 'm', but the FMU's 'M1.roll.w' is in 'rad/s'"),
    ("resources/drive_M1L.ssv", b'unit="s"', b'unit="furlong"',
     "parameter 'solver_max_step' (resources/drive_M1L.ssv): unit 'furlong', but the FMU's"),
    ("resources/drive_M1L.ssv", None, b"", "refers to 'resources/drive_M1L.ssv', which is not in the archive"),
])
def test_an_ssp_with_a_bad_experiment_name_unit_or_member_is_refused(ssp: Path, tmp_path: Path, member, old, new,
                                                                    expect) -> None:
    """Each refused before a component is built or a directory is named after one."""
    broken = _edited(ssp, tmp_path / "broken.ssp", member, old, new)
    with pytest.raises(SspError, match=re.escape(expect)):
        load_ssp(broken, tmp_path / "work")
    assert not list(tmp_path.glob("**/ESCAPED")) and not list(Path(tempfile.gettempdir()).glob("cosim-x*"))


def test_an_ssps_start_time_is_where_the_run_starts(ssp: Path, tmp_path: Path) -> None:
    shifted = _edited(ssp, tmp_path / "shifted.ssp", SSD, b'startTime="0" stopTime="3.0"',
                      b'startTime="5" stopTime="5.05"')
    cmd = [sys.executable, "-m", "cosim", "ssp", "import", str(shifted), "--out", str(tmp_path / "out")]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "completed at t = 5.05 s" in proc.stdout, proc.stderr
    t = read_results(tmp_path / "out")["time_s"]
    assert t[0] == 5.0 and t[-1] == pytest.approx(5.05) and len(t) == 51


@pytest.mark.parametrize("ramp_s", [0.5, 0.0])
def test_the_gait_fmu_commands_what_the_hosts_gait_does(ramp_s: float) -> None:
    """Each 10 ms the FMU samples the travel it was given over the step before (Jacobi); the
    host's gait, given the same travel at the same times, commands the same speeds."""

    scn = load(SCENARIO)
    scn = scn.replace("gait", ramp_s=ramp_s)
    elements, _ = system_of(scn)
    gait_fmu = elements[1].component
    s0 = dict(elements[1].values)["s0"]
    travel = lambda t: s0 + 0.6 * t   # noqa: E731  (m; crosses stop_after = 1 m at 1.67 s)
    sim = Master([gait_fmu], host=lambda t_ns, y: {"gait.s": travel(t_ns * 1e-9)}, host_inputs=["gait.s"])
    with sim:
        d = sim.run(3_000_000_000).data
    gait = build(scn).gait
    rows = np.flatnonzero(d["time_ns"] % 10_000_000 == 0)
    ours = [gait.command(t * 1e-9, travel(max(t - 1_000_000, 0) * 1e-9)) / gait.r for t in d["time_ns"][rows]]
    np.testing.assert_allclose(d["gait.w_ref"][rows], ours, rtol=0, atol=1e-12)
    assert max(ours) == pytest.approx(scn.gait.speed_m_s / gait.r) and ours[-1] == 0.0
