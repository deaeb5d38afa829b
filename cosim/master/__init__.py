"""Co-simulation master: components, connections, the stepping loop and result files.

    Port(name, unit, start, description, type)
                                              one input or output (Real, Integer,
                                              Enumeration or Boolean)
    Component                                 the interface every stepped thing implements
    as_component(obj)                         the same for a duck-typed object (ports as
                                              (name, unit) tuples, get_state() without reuse)
    FMUComponent(name, fmu, parameters)       an FMI 2.0 CS FMU over FMPy (fast path)
    Connection, Wiring, parse_connection      'a.y -> b.u', validated and resolved
    HostController(function, inputs, period_ns), SignalView
                                              the in-process host-controller seam
    StepControl(h_min_ns, h_max_ns, rtol, atol, outputs)
                                              optional step doubling with rollback
    Master(components, connections, step_ns=, order=, ...)
        .run(stop_ns, out_dir=, ...) -> RunResult
        .initialize / .advance / .get_state / .set_state / .terminate / .close
    read_results(path) -> dict of arrays, iter_results(path, columns) -> blocks of rows,
    read_units(path), ResultWriter, write_json (atomic)
    seconds_to_ns, ns_to_s, format_ns         integer-nanosecond time
    CosimError, ConfigurationError, ComponentError, NonFiniteOutputError, InvariantViolation,
    DiskFullError; Terminated (SIGTERM during a run); FMUTerminated (an FMU asked to end:
    run() ends with status 'terminated', advance() raises it)

Time is integer nanoseconds everywhere; values are SI.

Example (a drive pushing a Python load, a host setting the speed at 100 Hz):

    drive = FMUComponent("drive", "fmus/build/DriveMotor.fmu", {"tau_max": 1.0})
    load = MyLoad("load")                       # any Component subclass
    sim = Master([drive, load],
                 ["drive.w_out -> load.w_drive", "load.tau -> drive.tau_load"],
                 step_ns=1_000_000, order="gauss-seidel",
                 host=HostController(lambda t, y: {"drive.w_ref": 10.0}, ["drive.w_ref"],
                                     period_ns=10_000_000))
    with sim:
        result = sim.run(seconds_to_ns(2.0), out_dir="results/demo", tqdm=True)
    data = read_results("results/demo")          # {'time_ns': ..., 'drive.w_out': ...}
"""
from .component import Component, Port, as_component, as_port
from .connections import Connection, Wiring, parse_connection, split_name
from .errors import (
                     ComponentError,
                     ConfigurationError,
                     CosimError,
                     DiskFullError,
                     FMUTerminated,
                     InvariantViolation,
                     NonFiniteOutputError,
)
from .fmu import FMUComponent
from .host import HostController, SignalView
from .master import Master, MasterState, RunResult
from .results import ResultWriter, iter_results, read_results, read_units, results_info, versions, write_json
from .signals import Terminated
from .simtime import format_ns, ns_to_s, seconds_to_ns
from .stepcontrol import StepControl

__all__ = [
    "ComponentError", "Component", "DiskFullError", "FMUTerminated", "Terminated", "iter_results", "results_info",
    "write_json", "as_component", "as_port", "ConfigurationError", "Connection", "CosimError", "FMUComponent",
    "HostController", "InvariantViolation", "Master", "MasterState", "NonFiniteOutputError", "Port", "ResultWriter",
    "RunResult", "SignalView", "StepControl", "Wiring", "format_ns", "ns_to_s", "parse_connection",
    "read_results", "read_units", "seconds_to_ns", "split_name", "versions",
]
