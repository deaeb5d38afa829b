"""FMI 2.0 behaviour of the generated FMUs: validation, CS and ME, state save/restore
and serialization, directional derivatives, typed access, and the errors the standard
asks for. Runs on the small test oscillator and on every FMU that `make fmus` built."""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest
from conftest import built_fmus
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

ALL = built_fmus()


def _all_fmus(fixture_fmu: Path) -> list[Path]:
    return [fixture_fmu] + ALL


def test_make_fmus_built_the_actuators() -> None:
    names = {p.stem for p in ALL}
    assert {"DriveMotor", "HingeSEA", "RollMotor"} <= names, f"make fmus left only {sorted(names)}"


@pytest.mark.parametrize("fmu", ALL, ids=[p.stem for p in ALL])
def test_built_fmu_validates(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []


def test_fixture_validates(fixture_fmu: Path) -> None:
    assert validate_fmu(str(fixture_fmu)) == []


def _inputs_constant(loaded, value: float = 0.1):
    names = loaded.names("input")
    if not names:
        return None
    dt = [("time", float)] + [(n, float) for n in names]
    return np.array([(0.0, *[value] * len(names)), (1.0, *[value] * len(names))], dtype=dt)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_simulates_in_cs_and_me(fixture_fmu: Path, load, fmi_type: str) -> None:
    for fmu in _all_fmus(fixture_fmu):
        L = load(fmu)
        res = simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=0.2, output_interval=1e-3,
                           input=_inputs_constant(L), output=L.names("output"))
        assert len(res) >= 200
        for n in L.names("output"):
            assert np.all(np.isfinite(res[n])), (fmu.stem, n)


def test_cs_and_me_agree_on_oscillator(fixture_fmu: Path) -> None:
    inp = np.array([(0.0, 0.3), (1.0, 0.3)], dtype=[("time", float), ("F", float)])
    cs = simulate_fmu(str(fixture_fmu), fmi_type="CoSimulation", stop_time=1.0, output_interval=1e-3, input=inp)
    me = simulate_fmu(str(fixture_fmu), fmi_type="ModelExchange", stop_time=1.0, output_interval=1e-3, input=inp,
                      solver="CVode", relative_tolerance=1e-10)
    # Analytic check as well: static deflection F/k after decay (zeta ~ 0.09, t = 1 s: not settled), so
    # compare the two integrators against each other at every point.
    assert np.max(np.abs(cs["x"] - me["x"])) < 1e-7


def _steps(s, vr_in, n, t0, h, u=0.2):
    t = t0
    for _ in range(n):
        s.setReal(vr_in, [u] * len(vr_in))
        s.doStep(t, h)
        t += h
    return t


def test_state_save_restore_and_serialize_bit_identical(fixture_fmu: Path, load) -> None:
    for fmu in _all_fmus(fixture_fmu):
        L = load(fmu)
        s = L.started("cs")
        vr_in = [L.vr[n] for n in L.names("input")]
        vr_all = [v.valueReference for v in L.md.modelVariables if v.type == "Real"]
        t = _steps(s, vr_in, 50, 0.0, 1e-3)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        t_end = _steps(s, vr_in, 50, t, 1e-3, u=0.5)
        ref = np.array(s.getReal(vr_all))
        s.setFMUstate(state)
        _steps(s, vr_in, 50, t, 1e-3, u=0.5)
        again = np.array(s.getReal(vr_all))
        assert ref.tobytes() == again.tobytes(), fmu.stem
        restored = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored)
        _steps(s, vr_in, 50, t, 1e-3, u=0.5)
        assert np.array(s.getReal(vr_all)).tobytes() == ref.tobytes(), fmu.stem
        s.freeFMUstate(state)
        s.freeFMUstate(restored)
        assert t_end > t
        s.terminate()
        s.freeInstance()


def test_directional_derivatives_match_finite_differences(fixture_fmu: Path, load) -> None:
    for fmu in _all_fmus(fixture_fmu):
        L = load(fmu)
        m = L.started("me")
        nx = len(L.md.derivatives)
        x_vr = [d.variable.derivative.valueReference for d in L.md.derivatives]
        dx_vr = [d.variable.valueReference for d in L.md.derivatives]
        out_vr = [o.variable.valueReference for o in L.md.outputs]
        in_vr = [L.vr[n] for n in L.names("input")]
        rng = np.random.default_rng(1)
        x = np.array(m.getReal(x_vr)) + 0.01 * rng.standard_normal(nx)
        m.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        if in_vr:
            m.setReal(in_vr, list(0.1 + 0.05 * rng.standard_normal(len(in_vr))))
        unknown = dx_vr + out_vr
        for k, known in enumerate(x_vr + in_vr):
            analytic = np.array(m.getDirectionalDerivative(unknown, [known], [1.0]))
            h = 1e-6
            def f(delta):
                if k < nx:
                    xx = x.copy()
                    xx[k] += delta
                    m.setContinuousStates((ctypes.c_double * nx)(*xx), nx)
                else:
                    base = m.getReal([known])[0]
                    m.setReal([known], [base + delta])
                val = np.array(m.getReal(unknown))
                if k < nx:
                    m.setContinuousStates((ctypes.c_double * nx)(*x), nx)
                else:
                    m.setReal([known], [base])
                return val
            fd = (f(h) - f(-h)) / (2 * h)
            scale = np.maximum(1.0, np.abs(fd))
            assert np.all(np.abs(analytic - fd) <= 1e-4 * scale), (fmu.stem, known, analytic, fd)
        m.terminate()
        m.freeInstance()


def test_dostep_rejects_bad_step_and_time_mismatch(fixture_fmu: Path, load) -> None:
    L = load(fixture_fmu)
    for bad in [(0.0, 0.0), (0.0, -1e-3), (0.5, 1e-3)]:
        s = L.started()
        with pytest.raises(FMICallException):
            s.doStep(*bad)
        s.freeInstance()
    s = L.started()
    s.doStep(0.0, 1e-3)
    s.doStep(1e-3, 2.5e-3)  # variable step sizes are fine
    s.freeInstance()


def test_typed_access_boolean_integer_string(fixture_fmu: Path, load) -> None:
    L = load(fixture_fmu)
    assert L.var["doubleGain"].type == "Boolean" and L.var["nGain"].type == "Integer"
    s = L.slave()
    s.setBoolean([L.vr["doubleGain"]], [True])
    s.setInteger([L.vr["nGain"]], [3])
    s.setReal([L.vr["F"]], [0.2])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    assert s.getBoolean([L.vr["doubleGain"]]) == [True]
    assert s.getInteger([L.vr["nGain"]]) == [3]
    # der(v) = 2*3*F/m - k/m*x0 at t=0, computed from the parameters we set.
    a0 = s.getReal([L.vr["a"]])[0]
    assert a0 == pytest.approx(2 * 3 * 0.2 / 0.5 - 40.0 / 0.5 * 0.01, rel=1e-12)
    assert s.getReal([L.vr["wn"]])[0] == pytest.approx(np.sqrt(40.0 / 0.5), rel=1e-14)
    assert s.getString([]) == []
    with pytest.raises(FMICallException):
        s.getString([0])
    s.freeInstance()
    for call in (lambda s: s.getInteger([99]), lambda s: s.getBoolean([5]), lambda s: s.getReal([10_000]),
                 lambda s: s.getReal([L.vr["doubleGain"] + 10]), lambda s: s.setReal([L.vr["wn"]], [1.0]),
                 lambda s: s.setReal([L.vr["a"]], [1.0])):
        s = L.started()
        with pytest.raises(FMICallException):
            call(s)
        s.freeInstance()


def test_tunable_parameter_changes_calculated_parameter(fixture_fmu: Path, load) -> None:
    L = load(fixture_fmu)
    s = L.started()
    s.doStep(0.0, 1e-3)
    s.setReal([L.vr["k"]], [80.0])
    assert s.getReal([L.vr["wn"]])[0] == pytest.approx(np.sqrt(80.0 / 0.5), rel=1e-14)
    s.freeInstance()


def test_max_substep_parameter(fixture_fmu: Path, load) -> None:
    L = load(fixture_fmu)
    res = {}
    for h in (1e-4, 1e-3):
        s = L.slave()
        s.setReal([L.vr["solver_max_step"]], [h])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        t = 0.0
        for _ in range(10):
            s.doStep(t, 1e-2)
            t += 1e-2
        res[h] = s.getReal([L.vr["x"]])[0]
        s.freeInstance()
    # Fewer substeps, larger RK4 error: different, but both close (RK4 error ~ h^4).
    assert res[1e-4] != res[1e-3]
    assert abs(res[1e-4] - res[1e-3]) < 1e-6
    s = L.slave()
    with pytest.raises(FMICallException):
        s.setReal([L.vr["solver_max_step"]], [0.0])
    s.freeInstance()


def test_plain_c_master_gets_the_same_bits_as_fmpy(fixture_fmu: Path, load, tmp_path: Path) -> None:
    """A dlopen-only C master (tests/c/plain_master.c) reproduces FMPy's results exactly."""
    import platform
    import subprocess

    import fmpy

    exe = tmp_path / "plain_master"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c99", "-O1", f"-I{headers}", str(Path(__file__).parent / "c" / "plain_master.c"),
                    "-o", str(exe), "-ldl"], check=True)
    for fmu in _all_fmus(fixture_fmu):
        L = load(fmu)
        ins = L.names("input")
        outs = L.names("output")
        u = {n: 0.05 * (k + 1) for k, n in enumerate(ins)}
        so = Path(L.dir) / "binaries" / "linux64" / f"{L.md.coSimulation.modelIdentifier}.so"
        assert platform.system() == "Linux" and so.exists()
        args = [str(exe), str(so), L.md.guid, "0.2", "0.001", *[f"{L.vr[n]}={v!r}" for n, v in u.items()], "--",
                *[str(L.vr[n]) for n in outs]]
        proc = subprocess.run(args, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        plain = [float(v) for v in proc.stdout.split()]
        s = L.started("cs")
        t = 0.0
        for _ in range(200):
            s.setReal([L.vr[n] for n in ins], list(u.values()))
            s.doStep(t, 1e-3)
            t += 1e-3
        assert s.getReal([L.vr[n] for n in outs]) == plain, fmu.stem
        s.freeInstance()


def test_model_structure_dependencies_cover_the_jacobian(fixture_fmu: Path, load) -> None:
    """Declared Outputs/Derivatives dependencies contain every nonzero directional derivative,
    and the oscillator's are exactly the textbook ones."""
    for fmu in _all_fmus(fixture_fmu):
        L = load(fmu)
        index = {v.valueReference: k + 1 for k, v in enumerate(L.md.modelVariables) if v.type == "Real"}
        m = L.started("me")
        knowns = [d.variable.derivative.valueReference for d in L.md.derivatives] + [L.vr[n] for n in L.names("input")]
        rng = np.random.default_rng(3)
        nx = len(L.md.derivatives)
        x = np.array(m.getReal(knowns[:nx])) + 0.05 * rng.standard_normal(nx)
        m.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        if len(knowns) > nx:
            m.setReal(knowns[nx:], list(0.2 * rng.standard_normal(len(knowns) - nx)))
        for unknown in L.md.outputs + L.md.derivatives:
            declared = {d.valueReference for d in unknown.dependencies}
            for kv in knowns:
                dv = m.getDirectionalDerivative([unknown.variable.valueReference], [kv], [1.0])[0]
                if dv != 0.0:
                    assert kv in declared, (fmu.stem, unknown.variable.name, index[kv])
        m.freeInstance()
    L = load(fixture_fmu)
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in L.md.derivatives + L.md.outputs}
    assert deps == {"der(x)": ["v"], "der(v)": ["F", "v", "x"], "x": ["x"], "a": ["F", "v", "x"]}


def test_instantiate_frees_what_it_allocated_when_memory_runs_out(fixture_fmu: Path, load) -> None:
    from fmpy.fmi2 import (
        FMU2Slave,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    libc = ctypes.CDLL(None)
    libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    L = load(fixture_fmu)
    for fail_at in range(1, 14):   # the instance, its name, its work arrays: each one in turn
        live, calls = set(), [0]

        def alloc(n, size):
            calls[0] += 1
            if calls[0] == fail_at:
                return None
            p = libc.calloc(n, size)
            live.add(p)
            return p

        def free(p):
            if p:
                live.discard(p)
                libc.free(p)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(alloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        s = FMU2Slave(guid=L.md.guid, unzipDirectory=L.dir, modelIdentifier=L.md.coSimulation.modelIdentifier,
                      instanceName="oom")
        try:
            s.instantiate(callbacks=cb)
        except Exception:
            assert not live, f"allocation {fail_at} failed and {len(live)} blocks were not freed"
        else:
            assert calls[0] < fail_at   # every allocation succeeded
            s.freeInstance()
            assert not live
        finally:
            s.freeLibrary()
