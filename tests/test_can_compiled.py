"""The compiled bus (can_bus/c/bus.c) against the Python nodes it was written from: the
same frames, outputs, reports and results, byte for byte, on the shipped scenarios and on
fuzzed networks; and the runs it leaves to the Python path."""
from __future__ import annotations

import ctypes
import json
import math
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from can_helpers import MS, assemble, frames

from can_bus import compiled
from can_bus.busload import BusOverload
from can_bus.cia402_words import Mode
from can_bus.drives import DEFAULT_NODES, DriveKind, drives
from can_bus.layout import SETPOINT_PORT, fmu_name
from can_bus.network import CanConfig, CanNetwork, Drop
from cosim import scenario as S
from cosim.master import kernel
from cosim.run import simulate

pytestmark = [pytest.mark.skipif(compiled.library() is None, reason="no C compiler for can_bus/c/bus.c"),
              pytest.mark.filterwarnings("ignore::can_bus.network.BusLoadWarning")]   # fuzzed loads above 70 %

SHIPPED = sorted(p.stem for p in S.SCENARIO_DIR.glob("*.toml"))


def _with_engine(name: str, engine: str) -> S.Scenario:
    doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
    doc.setdefault("can", {})["engine"] = engine
    return S.parse(doc, S.SCENARIO_DIR / f"{name}.toml")


def _datasets(path: Path) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    with h5py.File(path) as f:
        f.visititems(lambda k, v: out.__setitem__(k, v[()].tobytes()) if isinstance(v, h5py.Dataset) else None)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_gives_the_same_bytes_on_both_engines(name, tmp_path, monkeypatch):
    # the Python nodes in the master's Python loop, the compiled bus in it, the compiled bus
    # in the stepping kernel (cosim/master/kernel.py), which the default run uses
    runs = {}
    for engine, loop in (("python", "loop"), ("compiled", "loop"), ("compiled", "kernel")):
        with monkeypatch.context() as mp:
            if loop == "loop":
                mp.setattr(kernel.Kernel, "for_master", classmethod(lambda cls, m: None))
            summary, _plots = simulate(_with_engine(name, engine), tmp_path / f"{engine}-{loop}", tqdm=False)
        runs[f"{engine}-{loop}"] = summary
    py = tmp_path / "python-loop"
    for other in ("compiled-loop", "compiled-kernel"):
        c = tmp_path / other
        for f in ("can.log", "results.csv"):
            assert (py / f).read_bytes() == (c / f).read_bytes(), (other, f)
        assert _datasets(py / "results.h5") == _datasets(c / "results.h5"), other
        assert runs["python-loop"]["checks"] == runs[other]["checks"]
        assert runs["python-loop"]["can"] == runs[other]["can"]
    engine = json.loads((c / "versions.json").read_text())["components"]["can"]["engine"]
    faults = bool(tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text()).get("can", {}).get("fault"))
    assert engine == ("python (injected faults)" if faults else "compiled")


def test_the_log_lines_timestamps_are_printfs():
    # the C side prints them without printf; ties of the sixth decimal (k/128 s) round half
    # to even as glibc's "%f" and Python's do
    lib, buf = compiled.library(), ctypes.create_string_buffer(64)
    rng = np.random.default_rng(3)
    values = [*(rng.integers(0, 10**13, 20000) / 1e9), *(k / 128 for k in range(3000)), 0.0, 1e-9, 2.0**40 + 0.5,
              *rng.uniform(0.0, 1e-5, 2000)]
    for v in values:
        n = lib.cbus_timestamp_text(float(v), buf)
        assert buf.raw[:n].decode() == f"{v:f}", v


# -- fuzzed networks --------------------------------------------------------------------
class FuzzHost:
    """A host function of the time, what it received and a seeded generator: setpoints in
    and beyond the DBC ranges, now and then not finite, a mapping of some of them, or
    nothing."""

    def __init__(self, seed: int, setpoints: list[str]):
        self.rng = np.random.default_rng(seed)
        self.setpoints = setpoints

    def __call__(self, t_ns, received):
        r = self.rng.random()
        if r < 0.05:
            return None
        feedback = [v for k, v in received.items() if k.endswith((".phi", ".q", ".w_out")) and math.isfinite(v)]
        values = self.rng.uniform(-45.0, 45.0, len(self.setpoints)) * self.rng.choice([0.01, 0.1, 1.0])
        values += 0.1 * sum(feedback)
        if r < 0.1:
            values[self.rng.integers(len(values))] = math.nan
        if r < 0.2:
            return {k: float(v) for k, v in zip(self.setpoints, values) if self.rng.random() < 0.5}
        return values.tolist()


def fuzz_config(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    names = list(DEFAULT_NODES)
    nodes = {n: DEFAULT_NODES[n] for n in sorted(rng.choice(names, rng.integers(1, len(names) + 1), replace=False),
                                                 key=DEFAULT_NODES.get)}
    pick = lambda xs: xs[int(rng.integers(len(xs)))]  # noqa: E731
    return {
        "nodes": nodes, "buses": int(rng.integers(1, 3)), "rate_hz": pick([50.0, 100.0, 200.0, 250.0]),
        "heartbeat_s": pick([0.0, 0.02, 0.1]), "latency_s": pick([0.0, 20e-6, 3e-4]),
        "interpolate": bool(rng.integers(2)), "rpdo_timeout_s": pick([None, 0.0, 0.003, 0.025]),
        "heartbeat_consumer_s": pick([None, 0.0, 0.01]),
        "modes": {DriveKind.CRAWLER: Mode.CSV, DriveKind.SEA: pick([Mode.CST, Mode.CSP]),
                  DriveKind.ROLL: pick([Mode.CSV, Mode.CSP])},
        "bitrate": pick([250_000, 500_000, 1_000_000]),
    }


def fuzz_run(seed: int, engine: str):
    """300 ms of a fuzzed network with fake drives, with a rollback in the middle: what
    every step gave and what the network reports."""
    cfg = fuzz_config(seed)
    nodes = cfg.pop("nodes")
    setpoints = _setpoints(nodes, cfg["modes"])
    try:
        m, net = assemble(nodes, FuzzHost(seed, setpoints), engine=engine, **cfg)
    except BusOverload:   # refused above 100 % load: the same network at the full bitrate
        m, net = assemble(nodes, FuzzHost(seed, setpoints), engine=engine, **{**cfg, "bitrate": 1_000_000})
    with m:
        m.initialize(0)
        rows = []
        for k in range(1, 301):
            if k == 150:
                state = m.get_state()
                m.advance(170 * MS)
                m.set_state(state)
            rows.append(m.advance(k * MS) and m._signals.copy())
    stats = net.stats()
    reports = (net.host.state_log, net.host.emcy, net.host.heartbeat_events, net.host.counters, net.host.calls,
               [(lk.node.counters, list(lk.node.bad_log), lk.node.watchdog_trips, lk.node.state, lk.node.nmt_state,
                 lk.node.sm.invalid_commands, lk.node.od.as_dict()) for lk in net.links])
    return net, np.array(rows), frames(net), stats, reports


def _setpoints(nodes, modes) -> list[str]:
    return [f"{fmu_name(d)}.{SETPOINT_PORT[(d.kind, modes[d.kind])][0]}" for d in drives(nodes)]


@pytest.mark.parametrize("seed", range(12))
def test_a_fuzzed_network_gives_the_same_frames_outputs_and_reports(seed):
    a_net, *a = fuzz_run(seed, "python")
    b_net, *b = fuzz_run(seed, "compiled")
    assert a_net.engine.startswith("python") and b_net.engine == "compiled"
    rows_a, frames_a, stats_a, reports_a = a
    rows_b, frames_b, stats_b, reports_b = b
    assert rows_a.tobytes() == rows_b.tobytes()
    assert frames_a == frames_b
    assert stats_a == stats_b
    assert reports_a == reports_b
    assert len(frames_a) > 50


@pytest.mark.parametrize("seed", [0, 5])
def test_a_compiled_bus_that_must_hand_over_often_gives_the_same(seed, monkeypatch):
    """Built with room for 72 frames and events per call (256 by default), the bus
    returns to be drained in the middle of a step: the run is the same as with the
    default build (which the test above holds to the Python nodes)."""
    a_net, *a = fuzz_run(seed, "compiled")
    monkeypatch.setattr(compiled, "DEFINES", ("OUT_CAP=72",))
    b_net, *b = fuzz_run(seed, "compiled")
    assert a_net._engine is not None and b_net._engine is not None
    assert b_net._engine.calls > a_net._engine.calls   # it did hand over mid-step
    for x, y in zip(a[:-1], b[:-1]):
        assert (x.tobytes() == y.tobytes()) if isinstance(x, np.ndarray) else x == y
    assert a[-1] == b[-1]


def test_the_fuzzed_set_reaches_the_watchdog_the_heartbeat_consumer_and_clipping():
    """The set above is worth its name: between them its networks fire RPDO watchdogs,
    lose and regain heartbeats, clip and refuse setpoints and ramp a restarted drive."""
    seen = {"rpdo_timeout": 0, "heartbeat": 0, "setpoint_clipped": 0, "setpoint_not_finite": 0, "tpdo_saturated": 0}
    for seed in range(12):
        net, _rows, _frames, stats, _reports = fuzz_run(seed, "compiled")
        seen["rpdo_timeout"] += sum(c.get("rpdo_timeout", 0) for c in stats["drive_counters"].values())
        seen["tpdo_saturated"] += sum(c.get("tpdo_saturated", 0) for c in stats["drive_counters"].values())
        seen["heartbeat"] += len(stats["heartbeat_events"])
        for k in ("setpoint_clipped", "setpoint_not_finite"):
            seen[k] += stats["host_counters"].get(k, 0)
    assert all(v > 0 for v in seen.values()), seen


def test_a_log_streamed_by_the_compiled_bus_is_python_cans(tmp_path):
    """can.log written from the C side's lines, the .asc from messages: as python-can's
    writers write them for the Python path."""
    out = {}
    for engine in ("python", "compiled"):
        m, net = assemble(DEFAULT_NODES, FuzzHost(3, _setpoints(DEFAULT_NODES, CanConfig().modes)), engine=engine)
        paths = net.stream_log(tmp_path / f"{engine}.log", tmp_path / f"{engine}.asc")
        m.run(200 * MS)
        net.close_log()
        out[engine] = [p.read_bytes() for p in paths]
    assert out["python"][0] == out["compiled"][0] and len(out["python"][0]) > 10_000
    strip = lambda b: b.split(b"\n", 2)[2]  # noqa: E731  (the .asc header carries the wall-clock date)
    assert strip(out["python"][1]) == strip(out["compiled"][1])


@pytest.mark.parametrize("kw, reason", [
    ({"engine": "python"}, "engine python chosen"),
    ({"drops": (Drop(0x201, every=3),)}, "dropped frames"),
    ({"transport": "virtual"}, "the virtual transport"),
    ({"stuffing": "exact"}, "exact bit stuffing"),
])
def test_what_the_compiled_path_does_not_carry_runs_on_the_python_one(kw, reason):
    net = CanNetwork(CanConfig(nodes={"M1L": 1}, **kw), None, [])
    assert net.engine == f"python ({reason})"


def test_the_scenario_offers_the_networks_engines_and_transports():
    """[can] engine and transport are checked by the scenario loader without importing the
    bus; their choices are the network's own."""
    from can_bus.network_config import ENGINES, TRANSPORTS

    assert S.SCHEMA["can"]["engine"].choices == ENGINES
    assert S.SCHEMA["can"]["transport"].choices == TRANSPORTS


def test_an_unknown_engine_is_refused():
    from can_bus.busload import ConfigError

    with pytest.raises(ConfigError, match="engine 'c': one of compiled, python"):
        CanNetwork(CanConfig(nodes={"M1L": 1}, engine="c"), None, [])


def test_an_actual_value_that_is_not_finite_stops_both_engines_alike():
    """A NaN the drive is to send in its TPDO: the Python codec cannot round it, nor can
    the C one; both say so the same way."""
    for engine in ("python", "compiled"):
        net = CanNetwork(CanConfig(nodes={"M1L": 1}, engine=engine), lambda t, r: [1.0], ["drive_M1L.w_ref"])
        u, y = np.zeros(len(net.inputs)), np.zeros(len(net.outputs))
        net.bind(u, y)
        net.setup(0)
        assert net.engine.startswith(engine)
        u[:] = math.nan
        with pytest.raises(ValueError, match="cannot convert float NaN to integer"):
            for k in range(30):
                net.step(k * MS, MS)
