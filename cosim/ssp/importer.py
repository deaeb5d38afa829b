"""An SSP 1.0 file into the master: its FMU components, parameter sets and connections.

    load_ssp(path, workdir) -> SspSystem      (FMPy's reader: the SSD and SSV validated)
    SspSystem.master(order=...) -> Master

Supported: one system of FMU components (no nested systems, no signal dictionaries, no
connection transformations), parameter bindings from .ssv files or inline, the SSD's
DefaultExperiment and the OSP fixed-step annotation libcosim reads. An SSV value naming
an FMU input becomes that input's fixed value; any other name is set before
initialization as the FMU's parameter (or a state's start value).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from cosim.master import FMUComponent, Master
from cosim.master.errors import ConfigurationError
from cosim.master.fmu import load_model_description
from cosim.master.simtime import seconds_to_ns

from .export import NS


class SspError(ValueError):
    """An SSP file this importer cannot run; the message names the file and the element."""


@dataclass
class SspSystem:
    path: Path
    components: list[FMUComponent]
    connections: list[str]
    fixed_inputs: dict[str, float] = field(default_factory=dict)
    start_s: float = 0.0
    stop_s: float | None = None
    step_s: float | None = None

    def master(self, step_s: float | None = None, order: str = "jacobi") -> Master:
        step = step_s if step_s is not None else self.step_s
        if step is None:
            raise SspError(f"{self.path}: no step size: its DefaultExperiment has no OSP FixedStepAlgorithm "
                           "baseStepSize; give one (--step-ms)")
        return Master(self.components, self.connections, step_ns=seconds_to_ns(step), order=order,
                      fixed_inputs=self.fixed_inputs)


def _value(kind: str, text: str):
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def _experiment(path: Path) -> tuple[float, float | None, float | None]:
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        return 0.0, None, None
    algorithm = de.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    stop = de.get("stopTime")
    step = algorithm.get("baseStepSize") if algorithm is not None else None
    return (float(de.get("startTime", 0.0)), float(stop) if stop else None, float(step) if step else None)


def load_ssp(path: Path | str, workdir: Path | str) -> SspSystem:
    """The system of an SSP file, its FMUs extracted below workdir."""
    from fmpy.ssp.ssd import Component, read_ssd

    path = Path(path)
    if not path.is_file():
        raise SspError(f"{path} does not exist (or is not a file)")
    try:
        ssd = read_ssd(str(path))
    except zipfile.BadZipFile:
        raise SspError(f"{path} is not an SSP file: not a zip archive") from None
    except KeyError:
        raise SspError(f"{path} is not an SSP file: it has no SystemStructure.ssd") from None
    except Exception as exc:  # lxml's schema errors
        raise SspError(f"{path}: SystemStructure.ssd is not valid SSP 1.0: {' '.join(str(exc).split())}") from None
    system = ssd.system
    others = [e for e in system.elements if not isinstance(e, Component)]
    if others or system.signalDictionaries:
        raise SspError(f"{path}: system '{system.name}' has nested systems or signal dictionaries; this importer runs "
                       "one flat system of FMU components")
    workdir = Path(workdir)
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    components, fixed = [], {}
    for c in system.elements:
        fmu = (workdir / c.source).resolve()
        if workdir.resolve() not in fmu.parents:
            raise SspError(f"{path}: component '{c.name}': source '{c.source}' is outside the SSP file")
        params = _parameters(c)
        try:
            md = load_model_description(fmu, f"component '{c.name}'")
        except ConfigurationError as exc:
            raise SspError(f"{path}: {exc}") from None
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        fixed.update({f"{c.name}.{k}": v for k, v in params.items() if k in inputs})
        try:
            components.append(FMUComponent(c.name, fmu, {k: v for k, v in params.items() if k not in inputs}))
        except ConfigurationError as exc:
            raise SspError(f"{path}: component '{c.name}': {exc}") from None
    for conn in system.connections:
        if getattr(conn, "linearTransformation", None) is not None:
            raise SspError(f"{path}: connection {conn.startElement}.{conn.startConnector} -> {conn.endElement}."
                           f"{conn.endConnector} has a LinearTransformation, which this importer does not apply")
    conns = [f"{c.startElement}.{c.startConnector} -> {c.endElement}.{c.endConnector}" for c in system.connections]
    start, stop, step = _experiment(path)
    return SspSystem(path, components, conns, fixed, start, stop, step)


def _parameters(component) -> dict:
    """Every value the component's parameter bindings give (the first binding wins, as
    in libcosim, when two give the same name)."""
    values: dict = {}
    for binding in component.parameterBindings:
        if binding.prefix:
            raise SspError(f"component '{component.name}': a parameter binding with a prefix is not supported")
        for pset in binding.parameterValues:
            for p in pset.parameters:
                values.setdefault(p.name, _value(p.type, p.value))
    return values
