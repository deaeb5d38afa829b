"""Connections: parsing, validation before the run (names, units, double drives) and the
index arrays the master steps with."""
from __future__ import annotations

import numpy as np
import pytest
from master_helpers import DRIVE, SpringLoad

from cosim.master import Component, ConfigurationError, Connection, FMUComponent, Master, Port, Wiring, parse_connection


class Box(Component):
    """A component that only has ports (wiring tests never step it)."""

    def __init__(self, name, inputs=(), outputs=()):
        super().__init__(name, [Port(*p) if isinstance(p, tuple) else Port(p) for p in inputs],
                         [Port(*p) if isinstance(p, tuple) else Port(p) for p in outputs])
        self.y = np.zeros(len(self.outputs))

    def setup(self, start_time_ns): pass
    def set_inputs(self, values): pass
    def step(self, t_ns, h_ns): pass
    def get_outputs(self): return self.y
    def get_state(self, reuse=None): return None
    def set_state(self, state): pass
    def terminate(self): pass


def boxes():
    motor = Box("motor", [("w_ref", "rad/s", 3.0), ("tau_load", "N.m")], [("w_out", "rad/s"), ("tau_out", "N.m")])
    load = Box("load", [("w_drive", "rad/s"), ("v", "m/s")], [("tau", "N.m"), ("force", "N")])
    return [motor, load]


def test_connection_forms() -> None:
    assert parse_connection("a.y -> b.u") == Connection("a.y", "b.u")
    assert parse_connection(("a.y", " b.u ")) == Connection("a.y", "b.u")
    assert str(parse_connection(Connection("a.x.y", "b.u"))) == "a.x.y -> b.u"
    with pytest.raises(ValueError, match="must read"):
        parse_connection("a.y => b.u")


def test_resolved_index_arrays() -> None:
    w = Wiring(boxes(), ["motor.w_out -> load.w_drive", ("load.tau", "motor.tau_load")],
               fixed_inputs={"load.v": 0.5})
    # signals: motor.w_out, motor.tau_out, load.tau, load.force | 4 input slots
    assert w.n_outputs == 4 and w.n_inputs == 4
    assert w.source_index.tolist() == [4, 2, 0, 7]   # w_ref own slot, tau_load <- load.tau, ...
    assert w.initial_signals[4:].tolist() == [3.0, 0.0, 0.0, 0.5]  # start, -, -, fixed
    assert w.unconnected == ["motor.w_ref", "load.v"]


def test_unknown_component_and_port_get_a_did_you_mean() -> None:
    with pytest.raises(ConfigurationError) as e:
        Wiring(boxes(), ["motr.w_out -> load.w_drive", "motor.w_ot -> load.w_drive", "load.tau -> motor.tau_lod"])
    msg = str(e.value)
    assert "3 problems" in msg
    assert "unknown component 'motr' (did you mean 'motor'?)" in msg
    assert "component 'motor' has no output 'w_ot' (did you mean 'w_out'?)" in msg
    assert "component 'motor' has no input 'tau_lod' (did you mean 'tau_load'?)" in msg


def test_input_used_as_a_source_is_explained() -> None:
    with pytest.raises(ConfigurationError,
                       match="'load.w_drive' is an input, but the source of a connection must be an output"):
        Wiring(boxes(), ["load.w_drive -> motor.w_ref"])


def test_unit_mismatch_names_both_ends_and_units() -> None:
    with pytest.raises(ConfigurationError) as e:
        Wiring(boxes(), ["load.force -> motor.tau_load"])
    msg = str(e.value)
    assert "unit mismatch" in msg and "load.force is in [N]" in msg and "motor.tau_load expects [N.m]" in msg


def test_unit_mismatch_against_an_fmu() -> None:
    drive = FMUComponent("drive", DRIVE)
    with pytest.raises(ConfigurationError, match=r"drive.v_track is in \[m/s\] but load.w_drive expects \[rad/s\]"):
        Master([drive, SpringLoad()], ["drive.v_track -> load.w_drive"])
    drive.close()


def test_an_input_connected_twice_is_an_error() -> None:
    with pytest.raises(ConfigurationError) as e:
        Wiring(boxes(), ["load.tau -> motor.tau_load", "motor.tau_out -> motor.tau_load"])
    assert "input 'motor.tau_load' is connected twice: from 'load.tau' and from 'motor.tau_out'" in str(e.value)


def test_fixed_and_host_inputs_are_validated() -> None:
    with pytest.raises(ConfigurationError) as e:
        Wiring(boxes(), ["load.tau -> motor.tau_load"],
               fixed_inputs={"motor.w_rf": 1.0, "motor.tau_load": 0.1, "load.v": float("nan")},
               host_inputs=["motor.tau_load"])
    msg = str(e.value)
    assert "fixed input 'motor.w_rf': component 'motor' has no input 'w_rf' (did you mean 'w_ref'?)" in msg
    assert "fixed input 'motor.tau_load' is also connected from 'load.tau'" in msg
    assert "fixed input 'load.v': must be a finite number [m/s], got nan" in msg
    assert "host input 'motor.tau_load' is also connected from 'load.tau'" in msg


def test_unconnected_inputs_are_listed_and_host_inputs_are_not() -> None:
    m = Master(boxes(), ["motor.w_out -> load.w_drive"], host=lambda t, y: None, host_inputs=["motor.w_ref"])
    assert m.unconnected_inputs == ["motor.tau_load", "load.v"]


def test_component_names_must_be_unique_and_dot_free() -> None:
    with pytest.raises(ConfigurationError) as e:
        Wiring([Box("a.b"), Box("c"), Box("c")])
    assert "must be non-empty, without dots" in str(e.value) and "two components are named 'c'" in str(e.value)


def test_master_settings_are_validated() -> None:
    with pytest.raises(ConfigurationError, match="did you mean 'gauss-seidel'"):
        Master(boxes(), order="gauss_seidel")
    with pytest.raises(ConfigurationError, match="positive integer number of nanoseconds"):
        Master(boxes(), step_ns=1e-3)
    with pytest.raises(ConfigurationError, match="not a multiple of step_ns"):
        Master(boxes(), host=lambda t, y: None, host_period_ns=1_500_000)
    with pytest.raises(ConfigurationError, match="unknown component 'lod'"):
        Master(boxes(), order="gauss-seidel", gauss_seidel_order=["lod", "motor"])
