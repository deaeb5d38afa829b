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

import math
import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.master import FMUComponent, Master
from cosim.master.component import name_problem
from cosim.master.errors import ConfigurationError
from cosim.master.fmu_file import load_model_description, unit_of
from cosim.master.simtime import seconds_to_ns
from fmus import units as U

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


def _time(path: Path, attribute: str, text: str | None, *, positive: bool = False) -> float | None:
    """An experiment time of the SSD (s): a finite number, >= 0 (> 0 if positive)."""
    if text is None or not text.strip():
        return None
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        raise SspError(f"{path}: DefaultExperiment {attribute}={text!r}: must be a finite number of seconds, "
                       f"{'> 0' if positive else '>= 0'}")
    return x


def _ssd_root(path: Path) -> ET.Element:
    """The SSD's XML (FMPy's reader keeps neither the connectors' units nor the OSP step)."""
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("SystemStructure.ssd"))


def _experiment(path: Path, root: ET.Element) -> tuple[float, float | None, float | None]:
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        return 0.0, None, None
    algorithm = de.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    start = _time(path, "startTime", de.get("startTime")) or 0.0
    stop = _time(path, "stopTime", de.get("stopTime"))
    step = _time(path, "baseStepSize", algorithm.get("baseStepSize") if algorithm is not None else None,
                 positive=True)
    if stop is not None and stop <= start:
        raise SspError(f"{path}: DefaultExperiment stopTime={stop:g} is not after startTime={start:g}")
    return start, stop, step


def _connector_units(root: ET.Element) -> dict[tuple[str, str], str]:
    """(component, connector) -> the unit its SSD connector declares (Real connectors that give one)."""
    out = {}
    for comp in root.iterfind(".//ssd:Elements/ssd:Component", NS):
        for conn in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            real = conn.find("ssc:Real", NS)
            if real is not None and real.get("unit"):
                out[(comp.get("name", ""), conn.get("name", ""))] = real.get("unit", "")
    return out


def _same_unit(a: str, b: str) -> bool:
    """Two unit names that mean the same (this importer converts no units)."""
    if a == b:
        return True
    try:
        return U.base_exponents(a or "1") == U.base_exponents(b or "1")
    except U.UnitError:
        return False


def _check_unit(path: Path, where: str, given: str | None, md: Any, name: str) -> None:
    variable = next((v for v in md.modelVariables if v.name == name), None)
    if variable is None or not given:
        return
    declared = unit_of(variable)
    if not _same_unit(given, declared):
        raise SspError(f"{path}: {where}: unit {given!r}, but the FMU's '{name}' is in {declared or 'no unit'!r} "
                       "(this importer converts no units: give the FMU's unit)")


def load_ssp(path: Path | str, workdir: Path | str) -> SspSystem:
    """The system of an SSP file, its FMUs extracted below workdir."""
    path = Path(path)
    system = _read_system(path)
    for c in system.elements:   # names first: a name becomes part of a directory's name
        problem = name_problem(c.name)
        if problem:
            raise SspError(f"{path}: {problem}")
    root = _ssd_root(path)
    start, stop, step = _experiment(path, root)   # before anything is extracted or loaded
    units = _connector_units(root)
    workdir = Path(workdir)
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    components, fixed = [], {}
    for c in system.elements:
        fmu = (workdir / c.source).resolve()
        if workdir.resolve() not in fmu.parents:
            raise SspError(f"{path}: component '{c.name}': source '{c.source}' is outside the SSP file")
        try:
            md = load_model_description(fmu, f"component '{c.name}'")
        except ConfigurationError as exc:
            raise SspError(f"{path}: {exc}") from None
        for connector in c.connectors:
            _check_unit(path, f"component '{c.name}' connector '{connector.name}'",
                        units.get((c.name, connector.name)), md, connector.name)
        params = _parameters(path, c, md)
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
    return SspSystem(path, components, conns, fixed, start, stop, step)


def _read_system(path: Path) -> Any:
    """The one flat system of an SSP file, read and validated by FMPy."""
    from fmpy.ssp.ssd import Component, read_ssd

    if not path.is_file():
        raise SspError(f"{path} does not exist (or is not a file)")
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        ssd = read_ssd(str(path))
    except zipfile.BadZipFile:
        raise SspError(f"{path} is not an SSP file: not a zip archive") from None
    except KeyError as exc:   # a file the SSD names is not in the archive
        if "SystemStructure.ssd" not in names:
            raise SspError(f"{path} is not an SSP file: it has no SystemStructure.ssd") from None
        missing = re.search(r"named '([^']*)'", str(exc))
        raise SspError(f"{path}: SystemStructure.ssd refers to {missing[1] if missing else 'a file'!r}, "
                       "which is not in the archive") from None
    except Exception as exc:  # lxml's schema errors
        raise SspError(f"{path}: SystemStructure.ssd is not valid SSP 1.0: {' '.join(str(exc).split())}") from None
    system = ssd.system
    others = [e for e in system.elements if not isinstance(e, Component)]
    if others or system.signalDictionaries:
        raise SspError(f"{path}: system '{system.name}' has nested systems or signal dictionaries; this importer runs "
                       "one flat system of FMU components")
    return system


def _parameters(path: Path, component: Any, md: Any) -> dict:
    """Every value the component's parameter bindings give (the first binding wins, as
    in libcosim, when two give the same name), each in the FMU variable's unit."""
    values: dict = {}
    for binding in component.parameterBindings:
        if binding.prefix:
            raise SspError(f"{path}: component '{component.name}': a parameter binding with a prefix is not supported")
        for pset in binding.parameterValues:
            for p in pset.parameters:
                where = f"component '{component.name}' parameter '{p.name}' ({binding.source or 'inline'})"
                _check_unit(path, where, getattr(p, "unit", None), md, p.name)
                try:
                    values.setdefault(p.name, _value(p.type, p.value))
                except ValueError:
                    raise SspError(f"{path}: {where}: value {p.value!r} is not a {p.type}") from None
    return values
