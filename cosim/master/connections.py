"""Connections 'component.port -> component.port', validated and resolved into index arrays.

The master keeps one float64 signal vector:

    [ outputs of component 0 | outputs of component 1 | ... | one slot per input ]

Each input reads either the output it is connected to or its own slot, which holds its
fixed value (scenario), its start value, or the host controller's latest setpoint. So
gathering every input of a step is one `signals.take(source_index)`; nothing is looked
up by name while stepping.
"""
from __future__ import annotations

import graphlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .component import Component, Port, as_component, check_value, name_problem
from .errors import ConfigurationError, did_you_mean


@dataclass(frozen=True)
class Connection:
    """An output feeding an input, both written 'component.port'."""

    source: str
    target: str

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


def split_name(full: str) -> tuple[str, str]:
    """'drive.w_out' -> ('drive', 'w_out'); component names have no dot, port names may."""
    comp, dot, port = full.strip().partition(".")
    if not dot or not comp or not port:
        raise ValueError(f"'{full}' is not of the form 'component.port'")
    return comp, port


def parse_connection(spec) -> Connection:
    """'a.y -> b.u', ('a.y', 'b.u') or a Connection."""
    if isinstance(spec, Connection):
        return spec
    if isinstance(spec, str):
        parts = spec.split("->")
        if len(parts) != 2:
            raise ValueError(f"connection '{spec}' must read 'component.output -> component.input'")
        return Connection(parts[0].strip(), parts[1].strip())
    if isinstance(spec, (tuple, list)) and len(spec) == 2 and all(isinstance(s, str) for s in spec):
        return Connection(spec[0].strip(), spec[1].strip())
    raise ValueError(f"connection {spec!r} must be a string 'a.y -> b.u' or a pair ('a.y', 'b.u')")


def _unit(port: Port) -> str:
    return port.unit or ""


class Wiring:
    """The validated, resolved connection graph of a set of components.

    Raises ConfigurationError listing every problem found (unknown component or port with
    a did-you-mean, unit mismatch naming both ends, an input driven twice, bad fixed
    values). Attributes used by the master:

      out_slices[i], in_slices[i]   where component i's outputs / inputs sit in the
                                    signal vector / the input vector
      source_index                  (n_inputs,) int64 index into the signal vector
      initial_signals               signal vector with fixed/start values in input slots
      output_index, input_index     'comp.port' -> index (signals / input vector)
      slot_index                    'comp.port' of an input -> its own slot in signals
      unconnected                   inputs neither connected nor host-driven
    """

    def __init__(self, components: Sequence[Component], connections: Iterable = (),
                 fixed_inputs: Mapping[str, float] | None = None,
                 host_inputs: Sequence[str] | None = None):
        problems: list[str] = []
        self.components = []
        for c in components:
            try:
                self.components.append(as_component(c))
            except TypeError as e:
                problems.append(str(e))
        if problems:
            raise ConfigurationError(problems)
        self._check_components(problems)
        if problems:
            raise ConfigurationError(problems)
        self.by_name = {c.name: c for c in self.components}
        self._lay_out()
        self._connect(connections, problems)
        self._fix(fixed_inputs or {}, problems)
        self._host(host_inputs or (), problems)
        if problems:
            raise ConfigurationError(problems)
        self._index_sources()

    # -- the stages ---------------------------------------------------------------------
    def _lay_out(self) -> None:
        """Each component's outputs and inputs get their slots, in component order."""
        self.out_slices: list[slice] = []
        self.in_slices: list[slice] = []
        self.output_ports: dict[str, Port] = {}
        self.input_ports: dict[str, Port] = {}
        self.output_index: dict[str, int] = {}
        self.input_index: dict[str, int] = {}
        n_out = n_in = 0
        for c in self.components:
            self.out_slices.append(slice(n_out, n_out + len(c.outputs)))
            self.in_slices.append(slice(n_in, n_in + len(c.inputs)))
            for p in c.outputs:
                self.output_ports[f"{c.name}.{p.name}"] = p
                self.output_index[f"{c.name}.{p.name}"] = n_out
                n_out += 1
            for p in c.inputs:
                self.input_ports[f"{c.name}.{p.name}"] = p
                self.input_index[f"{c.name}.{p.name}"] = n_in
                n_in += 1
        self.n_outputs, self.n_inputs = n_out, n_in
        self.slot_index = {name: n_out + j for name, j in self.input_index.items()}

    def _connect(self, connections: Iterable, problems: list[str]) -> None:
        self.connections: list[Connection] = []
        self.driven_by: dict[str, str] = {}
        for spec in connections:
            try:
                conn = parse_connection(spec)
            except ValueError as e:
                problems.append(str(e))
                continue
            src = self._resolve(conn.source, "source", conn, problems)
            dst = self._resolve(conn.target, "target", conn, problems)
            if src is None or dst is None:
                continue
            problem = self._mismatch(conn)
            if problem:
                problems.append(problem)
                continue
            self.driven_by[conn.target] = conn.source
            self.connections.append(conn)

    def _mismatch(self, conn: Connection) -> str | None:
        """Why the two (resolved) ends cannot be joined: type, unit, an input fed twice."""
        sp, tp = self.output_ports[conn.source], self.input_ports[conn.target]
        su, tu = _unit(sp), _unit(tp)
        if (sp.type, sp.declared_type) != (tp.type, tp.declared_type):
            return (f"type mismatch in '{conn}': {conn.source} is {sp.type_text()} but {conn.target} "
                    f"is {tp.type_text()} (a connection joins variables of the same type)")
        if su != tu:
            return (f"unit mismatch in '{conn}': {conn.source} is in [{su or 'no unit'}] "
                    f"but {conn.target} expects [{tu or 'no unit'}]")
        if conn.target in self.driven_by:
            return (f"input '{conn.target}' is connected twice: from '{self.driven_by[conn.target]}' "
                    f"and from '{conn.source}'")
        return None

    def _fix(self, fixed_inputs: Mapping[str, float], problems: list[str]) -> None:
        self.fixed_inputs: dict[str, float] = {}
        for name, value in fixed_inputs.items():
            if self._check_input_name(name, "fixed input", problems):
                if name in self.driven_by:
                    problems.append(f"fixed input '{name}' is also connected from '{self.driven_by[name]}'")
                else:
                    try:
                        self.fixed_inputs[name] = check_value(self.input_ports[name], value)
                    except (TypeError, ValueError) as e:
                        problems.append(f"fixed input '{name}': {e}")

    def _host(self, host_inputs: Sequence[str], problems: list[str]) -> None:
        self.host_inputs: list[str] = []
        for name in host_inputs:
            if self._check_input_name(name, "host input", problems):
                if name in self.driven_by:
                    problems.append(f"host input '{name}' is also connected from '{self.driven_by[name]}'")
                elif name in self.host_inputs:
                    problems.append(f"host input '{name}' is listed twice")
                else:
                    self.host_inputs.append(name)

    def _index_sources(self) -> None:
        """Where every input reads from: its source's output slot, else its own slot
        (holding the fixed value or the start value)."""
        n_out = self.n_outputs
        self.source_index = np.empty(self.n_inputs, dtype=np.intp)
        self.initial_signals = np.zeros(n_out + self.n_inputs)
        for name, j in self.input_index.items():
            if name in self.driven_by:
                self.source_index[j] = self.output_index[self.driven_by[name]]
            else:
                self.source_index[j] = n_out + j
            self.initial_signals[n_out + j] = self.fixed_inputs.get(name, self.input_ports[name].start)
        self.unconnected = [n for n in self.input_index
                            if n not in self.driven_by and n not in self.host_inputs]

    # -- checks --------------------------------------------------------------------------
    def _check_components(self, problems: list[str]) -> None:
        seen: set[str] = set()
        for c in self.components:
            problem = name_problem(c.name)
            if problem:
                problems.append(problem)
            if c.name in seen:
                problems.append(f"two components are named '{c.name}'")
            seen.add(c.name)
            names = [p.name for p in c.inputs] + [p.name for p in c.outputs]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                problems.append(f"component '{c.name}' has ports with the same name: {', '.join(dup)}")

    def _resolve(self, full: str, end: str, conn: Connection, problems: list[str]) -> str | None:
        try:
            comp, port = split_name(full)
        except ValueError as e:
            problems.append(f"in '{conn}': {e}")
            return None
        c = self.by_name.get(comp)
        if c is None:
            problems.append(f"in '{conn}': unknown component '{comp}'"
                            + did_you_mean(comp, self.by_name, "component"))
            return None
        want, other = (c.outputs, c.inputs) if end == "source" else (c.inputs, c.outputs)
        kind, other_kind = ("output", "input") if end == "source" else ("input", "output")
        names = [p.name for p in want]
        if port in names:
            return full
        if port in [p.name for p in other]:
            problems.append(f"in '{conn}': '{full}' is an {other_kind}, but the {end} of a connection "
                            f"must be an {kind} (connections run output -> input)")
        elif port in getattr(c, "string_ports", ()):
            problems.append(f"in '{conn}': '{full}' is a String {kind}, which the master does not exchange "
                            "(its signals are numbers; a String input keeps its start value)")
        else:
            problems.append(f"in '{conn}': component '{comp}' has no {kind} '{port}'"
                            + did_you_mean(port, names, kind))
        return None

    def _check_input_name(self, name: str, what: str, problems: list[str]) -> bool:
        if name in self.input_ports:
            return True
        comp, _, port = name.partition(".")
        if comp not in self.by_name:
            problems.append(f"{what} '{name}': unknown component '{comp}'"
                            + did_you_mean(comp, self.by_name, "component"))
        else:
            problems.append(f"{what} '{name}': component '{comp}' has no input '{port}'"
                            + did_you_mean(port, [p.name for p in self.by_name[comp].inputs], "input"))
        return False

    def initialization_order(self) -> list[tuple[str, int, int]]:
        """('in', component, input index) and ('out', component, output index) in an order
        where each connected input comes after the output that feeds it and each output
        after the inputs it depends on at initialization; a cycle is an algebraic loop."""
        graph: dict[tuple[str, int, int], list[tuple[str, int, int]]] = {}
        problems = []
        for i, c in enumerate(self.components):
            deps = c.initial_dependencies()
            if len(deps) != len(c.outputs):
                problems.append(f"component '{c.name}': initial_dependencies gives {len(deps)} entries for "
                                f"{len(c.outputs)} outputs")
                continue
            first_in, first_out = self.in_slices[i].start, self.out_slices[i].start
            for local, d in enumerate(deps):
                graph[("out", i, first_out + local)] = [("in", i, first_in + j) for j in d]
        if problems:
            raise ConfigurationError(problems)
        owner = {k: i for i, sl in enumerate(self.out_slices) for k in range(sl.start, sl.stop)}
        for i, sl in enumerate(self.in_slices):
            for j in range(sl.start, sl.stop):
                src = int(self.source_index[j])
                if src < self.n_outputs:
                    graph[("in", i, j)] = [("out", owner[src], src)]
        try:
            # only connected inputs (graph keys) and outputs with dependencies need visiting
            return [node for node in graphlib.TopologicalSorter(graph).static_order() if graph.get(node)]
        except graphlib.CycleError as e:
            outs, ins = list(self.output_index), list(self.input_index)
            names = [(outs if kind == "out" else ins)[index] for kind, _, index in e.args[1]]
            raise ConfigurationError(
                "algebraic loop at initialization: " + " -> ".join(names) + " (each input is fed by the output "
                "before it, and each output depends on the input before it by the component's initial "
                "dependencies, an FMU's ModelStructure/InitialUnknowns): no order gives every input its "
                "source's value; break the loop with a component whose output does not depend on its input "
                "at initialization") from None

    def describe(self) -> dict:
        return {"connections": [str(c) for c in self.connections],
                "fixed_inputs": dict(self.fixed_inputs),
                "host_inputs": list(self.host_inputs),
                "unconnected_inputs": list(self.unconnected)}
