"""Bad input gets one clear line and exit code 2, never a traceback; names from files stay
inside the output tree; a resumed sweep does not reuse runs of other models."""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim.master import ConfigurationError, FMUComponent

ROOT = Path(__file__).resolve().parents[1]
DRIVE = ROOT / "fmus" / "build" / "DriveMotor.fmu"


def command(*args: str, module: str = "cosim") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=ROOT)


def one_line_exit_2(proc: subprocess.CompletedProcess, *needles: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    line = [ln for ln in proc.stderr.strip().splitlines() if ln.startswith(("error", "usage", "python -m"))][-1]
    for n in needles:
        assert n in proc.stderr, proc.stderr
    return line


def _rewritten(tmp: Path, name: str, change) -> Path:
    """DriveMotor.fmu with each member passed through change(name, bytes) -> (name, bytes) | None."""
    out = tmp / name
    with zipfile.ZipFile(DRIVE) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            got = change(item.filename, zi.read(item.filename))
            if got is not None:
                zo.writestr(*got)
    return out


def _fmus(tmp: Path) -> dict[str, tuple[Path, str]]:
    empty = tmp / "empty.fmu"
    empty.write_bytes(b"")
    cut = tmp / "cut.fmu"
    cut.write_bytes(DRIVE.read_bytes()[:2000])
    md = "modelDescription.xml"
    return {
        "empty": (empty, "is not an FMU: not a readable zip archive"),
        "cut off": (cut, "is not an FMU: not a readable zip archive"),
        "malformed": (_rewritten(tmp, "bad.fmu", lambda n, d: (n, d[:len(d) // 2] if n == md else d)),
                      "bad.fmu: its modelDescription.xml is not valid"),
        "FMI 3.0": (_rewritten(tmp, "v3.fmu", lambda n, d: (n, d.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"')
                                                            if n == md else d)),
                    "is an FMI 3.0 FMU; this master runs FMI 2.0 Co-Simulation FMUs"),
        "ME only": (_rewritten(tmp, "me.fmu", lambda n, d: (n, _drop_cs(d) if n == md else d)),
                    "has no CoSimulation element (a Model Exchange-only FMU)"),
        "no binary": (_rewritten(tmp, "nobin.fmu", lambda n, d: None if n.startswith("binaries/") else (n, d)),
                      "has no binary for this platform (binaries/linux64/DriveMotor.so); it has no binaries"),
        "other platform": (_rewritten(tmp, "win.fmu", lambda n, d: (n.replace("linux64", "win64"), d)),
                           "it has binaries for win64"),
        "zip slip": (_rewritten(tmp, "slip.fmu", lambda n, d: ("../../ESCAPED" if n == "sources/model.c" else n, d)),
                     "its entry '../../ESCAPED' points outside the FMU"),
        "corrupt binary": (_rewritten(tmp, "so.fmu", lambda n, d: (n, b"\x7fELF" + bytes(64) if n.endswith(".so")
                                                                   else d)),
                           "its binary does not load on this machine"),
    }


def _drop_cs(xml: bytes) -> bytes:
    start = xml.index(b"<CoSimulation")
    end = xml.index(b"</CoSimulation>", start) + len(b"</CoSimulation>")
    return xml[:start] + xml[end:]


@pytest.mark.parametrize("case", ["empty", "cut off", "malformed", "FMI 3.0", "ME only", "no binary",
                                  "other platform", "zip slip", "corrupt binary"])
def test_a_file_that_is_not_a_usable_fmu_gets_a_message(tmp_path: Path, case: str) -> None:
    path, text = _fmus(tmp_path)[case]
    with pytest.raises(ConfigurationError) as info:
        FMUComponent("drive", path)
    msg = str(info.value)
    assert msg.startswith(f"component 'drive': {path}") and text in msg and "\n" not in msg
    assert not list(tmp_path.parent.parent.glob("**/ESCAPED"))


def test_a_path_a_directory_or_a_binary_file_as_input_gets_a_message(tmp_path: Path) -> None:
    (tmp_path / "x.toml").mkdir()
    (tmp_path / "bin.mo").write_bytes(bytes(range(256)))
    (tmp_path / "a_file").write_text("")
    (tmp_path / "nosegment.toml").write_text("[scenario]\nduration_s = 1\n[pipe]\ndiameter = 0.075\nmu = 0.5\n")
    one_line_exit_2(command("run", str(tmp_path / "x.toml")), "x.toml: a directory, not a scenario file")
    one_line_exit_2(command("run", "/etc/passwd"), "/etc/passwd: not a scenario file: a scenario file's name ends")
    one_line_exit_2(command("run", str(tmp_path / "nosegment.toml")), "add at least one [[pipe.segment]] table")
    one_line_exit_2(command("build", "A", "--sources", str(tmp_path / "bin.mo"), module="fmus"),
                    "bin.mo: not a Modelica text file (byte 128 is not UTF-8)")
    one_line_exit_2(command("build", "COCrIP.Actuators.DriveMotor", "-o", str(tmp_path / "a_file"), module="fmus"),
                    "a_file is a file, not a directory")


def test_an_unknown_modelica_type_names_the_file_and_line(tmp_path: Path) -> None:
    mo = tmp_path / "Bad.mo"
    mo.write_text("model Bad\n  Voltage v;\n  Real x(start = 0);\nequation\n  der(x) = -x;\n  v = x;\nend Bad;\n")
    proc = command("build", "--sources", str(mo), "-o", str(tmp_path / "out"), "Bad", module="fmus")
    one_line_exit_2(proc, f"{mo}:2: class 'Bad': Type Voltage of symbol v not found")


@pytest.mark.parametrize("case", ["a file", "missing parent", "name too long", "not writable"])
def test_an_unusable_output_directory_is_refused(tmp_path: Path, case: str) -> None:
    if case == "a file":
        out = tmp_path / "f"
        out.write_text("x")
        needle = "is a file, not a directory"
    elif case == "missing parent":
        out = tmp_path / "no" / "such" / "dir"
        needle = "its parent directory"
    elif case == "name too long":
        out = tmp_path / ("x" * 300)
        needle = "File name too long"
    else:
        if os.geteuid() == 0:   # root writes anywhere: a read-only file system instead
            out = Path("/proc/cosim-out")
            needle = "cannot be used"
        else:
            ro = tmp_path / "ro"
            ro.mkdir(mode=0o500)
            out = ro / "out"
            needle = "Permission denied"
    one_line_exit_2(command("run", "vertical_acrylic", "--out", str(out)), needle)


def test_a_binary_study_or_scenario_file_gets_a_message(tmp_path: Path) -> None:
    blob = tmp_path / "blob.toml"
    blob.write_bytes(bytes(range(256)) * 4)
    one_line_exit_2(command("sweep", str(blob)), f"{blob}: not a text file", "a study is a TOML file")
    one_line_exit_2(command("run", str(blob)), f"{blob}: not a text file", "a scenario is a TOML file")


@pytest.mark.parametrize("args, needle", [
    (("fuzz", "--seed", "-1"), "argument --seed: -1 is outside the allowed range 0 .. 4294967295"),
    (("fuzz", "--frames", "-5"), "argument --frames: -5 is outside the allowed range 1 .. 100000000"),
])
def test_can_bus_commands_refuse_unbounded_input(args, needle) -> None:
    one_line_exit_2(command(*args, module="can_bus"), needle)


def test_a_replay_into_an_unwritable_directory_is_refused_before_it_runs(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    one_line_exit_2(command("replay", "can_bus/examples/horizontal_0p5s.log", "--scenario", "horizontal",
                            "--out", str(blocker)), f"--out {blocker} is a file, not a directory")


def test_a_replay_of_unbounded_duration_is_refused() -> None:
    one_line_exit_2(command("replay", "can_bus/examples/horizontal_0p5s.log", "--scenario", "horizontal",
                            "--duration", "1e9"),
                    "allowed is a multiple of the step (0.001 s) up to 0.5 s (the log's end")


def test_names_from_files_stay_inside_the_output_tree(tmp_path: Path) -> None:
    scn = tmp_path / "s.toml"
    scn.write_text((ROOT / "cosim" / "scenarios" / "horizontal.toml").read_text()
                   .replace("[scenario]", '[scenario]\nname = "../../escaped"'))
    one_line_exit_2(command("run", str(scn)), "[scenario] name = '../../escaped': a name used in a path")
    study = tmp_path / "st.toml"
    study.write_text('[study]\nname = "../outside"\nscenarios = ["horizontal"]\n[[param]]\npath = "pipe.mu"\n'
                     'values = [0.5]\n')
    one_line_exit_2(command("sweep", str(study)), "[study] name = '../outside': a name used in a path")
    assert not (ROOT / "results" / "escaped").exists() and not (ROOT / "outside").exists()


def test_a_resumed_sweep_reruns_what_other_models_computed(tmp_path: Path, monkeypatch) -> None:
    from test_tuning_sweep import GRID, stub, write

    from cosim.tuning import study as T
    from cosim.tuning import sweep as W

    st = T.load(write(tmp_path, GRID.format(log="")))
    first = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    again = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    assert first.ran == 6 and again.ran == 0 and again.rerun_models_changed == 0
    monkeypatch.setattr(W, "models_fingerprint", lambda: "another-fmu-build")
    changed = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    assert changed.ran == 6 and changed.rerun_models_changed == 6
    assert {r["models"] for r in changed.rows} == {"another-fmu-build"}


def test_bad_input_leaves_an_earlier_run_alone(tmp_path: Path) -> None:
    out = tmp_path / "out"
    good = tmp_path / "good.toml"
    good.write_text((ROOT / "cosim" / "scenarios" / "horizontal.toml").read_text()
                    .replace("duration_s = 3.0", "duration_s = 0.2"))
    command("run", str(good), "--out", str(out), "--no-plots")
    before = sorted(p.name for p in out.iterdir())
    assert "summary.json" in before
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("[gait]", "[gait]\ndescend = true"))
    one_line_exit_2(command("run", str(bad), "--out", str(out)), "a descent needs a speed < 0")
    bad.write_text(good.read_text() + "[actuators.DriveMotor]\ntau_max = 0.0\n")
    one_line_exit_2(command("run", str(bad), "--out", str(out)), "tau_max = 0 is outside the allowed range")
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.mark.parametrize("args, needle", [
    (["design", "bend", "--steps", "36", "--plot", "{file}/k.png"], "--plot"),
    (["design", "elbow", "--step", "0.04", "--plot", "{dir}"], "is a directory"),
    (["design", "report", "--out", "{file}/r.md"], "--out"),
    (["elbow-map", "--quick", "--out", "{file}"], "is a file, not a directory"),
    (["sweep", "small", "--out", "{file}"], "is a file, not a directory"),
])
def test_unwritable_outputs_are_refused_before_the_work(tmp_path: Path, args: list, needle: str) -> None:
    f = tmp_path / "a-file"
    f.write_text("x")
    proc = command(*(a.format(file=f, dir=tmp_path) for a in args))
    one_line_exit_2(proc, needle)
    assert f.read_text() == "x"


@pytest.mark.parametrize("args, needle", [
    (["design", "vertical", "--stiffness", "-0.01", "0.01", "0.01", "0.01"], "k >= 0"),
    (["design", "elbow", "--stiffness", "0.01", "0.01", "nan", "0.01"], "k >= 0"),
    (["design", "elbow", "--step", "0.5"], "a submodule's length"),
    (["design", "vertical", "--stiffness", "0.01", "0.01", "0.01", "0.01", "--preload-deg", "0", "0", "0", "400"],
     "400 deg"),
    (["crosscheck", "mujoco", "--elbow", "0.06:50"], "0 < mu <= 2"),
])
def test_non_physical_springs_steps_and_friction_are_refused(args: list, needle: str) -> None:
    one_line_exit_2(command(*args), needle)


def test_unbounded_work_is_refused_in_one_line(tmp_path):
    """A study of a billion points, a 100k-deep TOML array, a pipe of 1e308 m and a solver
    step that would never return: each refused before any work, exit 2, one line."""
    from cosim import scenario as S

    root = Path(__file__).resolve().parents[1]

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=root, capture_output=True, text=True)

    study = tmp_path / "huge.toml"
    study.write_text('[study]\nscenarios = ["horizontal"]\n[[param]]\npath = "pipe.mu"\nmin = 0.3\nmax = 0.9\n'
                     "count = 1000000000\n")
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    base = (S.SCENARIO_DIR / "horizontal.toml").read_text()
    long_pipe = tmp_path / "long.toml"
    long_pipe.write_text(base.replace("length = 2.0", "length = 1e308", 1))
    tiny = tmp_path / "tiny.toml"
    tiny.write_text(base + "\n[actuators.DriveMotor]\nsolver_max_step = 1e-12\n")
    for args, needle in ((["sweep", str(study), "--out", str(tmp_path / "s")], "count = 1000000000"),
                         (["run", str(deep), "--out", str(tmp_path / "d")], "nested too deeply"),
                         (["run", str(long_pipe), "--out", str(tmp_path / "l")], "length = 1e+308"),
                         (["run", str(tiny), "--out", str(tmp_path / "t")], "solver_max_step = 1e-12 s")):
        proc = run(*args)
        err = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(err) == 1 and needle in err[0], (args, proc.stderr[-500:])


@pytest.mark.parametrize("values, needle", [("[5.0, 0.7]", "pipe.mu = 5.0"), ("[nan, 0.7]", "pipe.mu = nan")])
def test_a_swept_value_a_scenario_refuses_is_refused_when_the_study_loads(tmp_path, values, needle):
    study = tmp_path / "bad.toml"
    study.write_text(f'[study]\nscenarios = ["horizontal"]\n[[param]]\npath = "pipe.mu"\nvalues = {values}\n')
    proc = subprocess.run([sys.executable, "-m", "cosim", "sweep", str(study), "--out", str(tmp_path / "o")],
                          cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True)
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1 and needle in err[0]
    assert not (tmp_path / "o").exists()
