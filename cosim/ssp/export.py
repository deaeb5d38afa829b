"""A scenario as an SSP 1.0 file: SystemStructure.ssd, the FMUs and one .ssv per component.

    export_ssp(scenario, out) -> Path

The system is the scenario's assembly without the bus: the actuator FMUs, the robot-in-pipe
model and the gait as FMUs (cosim.ssp.models), their connections, and each component's
parameters and fixed inputs as an SSV parameter set. The SSD declares every connector
with its unit (and the units' SI exponents), the experiment and an OSP fixed-step
annotation that libcosim reads; the prefixes are the literal ssd/ssc/ssv/osp that
libcosim's parser expects.
"""
from __future__ import annotations

import dataclasses
import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from cosim.assembly import Assembly, build
from cosim.master import Component, FMUComponent
from cosim.master.simtime import format_ns
from cosim.scenario import Scenario, ScenarioError
from fmus import units as U
from fmus.discrete import build_discrete

from .models import gait_model, robot_model

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
BUILD = Path(__file__).resolve().parent / "build"
FMU_TYPE = "application/x-fmu-sharedlibrary"


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


@dataclasses.dataclass
class Element:
    """One component of the system: its FMU, ports and parameter values."""

    component: FMUComponent
    values: dict[str, float | int | bool | str]

    @property
    def name(self) -> str:
        return self.component.name

    @property
    def resource(self) -> str:
        return f"resources/{self.component.fmu_path.name}"


def system_of(scn: Scenario, build_dir: Path = BUILD) -> tuple[list[Element], list[tuple[str, str]]]:
    """The elements and connections of a scenario's SSP (its gait in place of the bus)."""
    if scn.can.fault or scn.can.sdo:
        raise ScenarioError(f"{scn.where('can')}: faults and SDO writes act on the bus, which the SSP system has "
                            "not: export a scenario without [[can.fault]] and [[can.sdo]]")
    no_bus = scn.replace("can", enabled=False)
    asm = build(no_bus)
    where = build_dir / scn.name
    robot = FMUComponent("robot", build_discrete(robot_model(asm), where / "RobotInPipe.fmu").fmu)
    gait = FMUComponent("gait", build_discrete(gait_model(asm), where / "Gait.fmu").fmu)
    elements = [Element(robot, _own_parameters(robot)), Element(gait, _own_parameters(gait))]
    for f in asm.fmus:
        fixed = {k.split(".", 1)[1]: v for k, v in asm.fixed_inputs.items() if k.split(".", 1)[0] == f.name}
        elements.append(Element(f, {**f.parameters, **fixed}))
    conns = list(asm.connections) + [("robot.ref.s", "gait.s")]
    conns += [("gait.w_ref", f"{d}.w_ref") for d in asm.drive_names]
    conns += [("gait.phi_ref", f"{r}.phi_ref") for r in asm.roll_names]
    conns += [("gait.q_ref", f"{h}.q_ref") for h in asm.sea_names]
    _check_ports(asm, elements)
    return elements, conns


def _own_parameters(comp: FMUComponent) -> dict[str, float | int | bool | str]:
    """The parameters an exported model carries, at their values (the scenario's)."""
    return {v.name: float(v.start) for v in comp.model_description.modelVariables
            if v.causality == "parameter" and v.name != "solver_max_step"}


def _check_ports(asm: Assembly, elements: list[Element]) -> None:
    """The robot FMU has the robot component's ports, in its order and units."""
    robot = elements[0].component
    want = [(p.name, p.unit) for p in asm.robot.inputs + asm.robot.outputs]
    have = [(p.name, p.unit) for p in robot.inputs + robot.outputs]
    if want != have:
        raise RuntimeError("the robot FMU's ports differ from the robot component's")


def _connectors(parent: ET.Element, comp: Component) -> None:
    conns = ET.SubElement(parent, _q("ssd:Connectors"))
    for kind, ports in (("input", comp.inputs), ("output", comp.outputs)):
        for p in ports:
            c = ET.SubElement(conns, _q("ssd:Connector"), {"name": p.name, "kind": kind})
            ET.SubElement(c, _q(f"ssc:{p.type if p.type != 'Enumeration' else 'Integer'}"),
                          {"unit": p.unit} if p.unit and p.type == "Real" else {})


def _units(root: ET.Element, elements: list[Element]) -> None:
    used = sorted({p.unit for e in elements for p in e.component.inputs + e.component.outputs
                   if p.unit and p.type == "Real"})
    units = ET.SubElement(root, _q("ssd:Units"))
    for name in used:
        u = ET.SubElement(units, _q("ssc:Unit"), {"name": name})
        try:
            factor, exps = U.base_exponents(name) or (1.0, {})
        except U.UnitError:
            factor, exps = 1.0, {}
        attrs = {b: str(x) for b, x in exps.items()}
        if factor != 1.0:
            attrs["factor"] = repr(factor)
        ET.SubElement(u, _q("ssc:BaseUnit"), attrs)


def ssd_xml(scn: Scenario, elements: list[Element], conns: list[tuple[str, str]]) -> bytes:
    root = ET.Element(_q("ssd:SystemStructureDescription"), {"name": scn.name, "version": "1.0"})
    system = ET.SubElement(root, _q("ssd:System"), {"name": scn.name, "description": scn.scenario.description})
    els = ET.SubElement(system, _q("ssd:Elements"))
    for e in elements:
        c = ET.SubElement(els, _q("ssd:Component"), {"name": e.name, "type": FMU_TYPE, "source": e.resource})
        _connectors(c, e.component)
        if e.values:
            pb = ET.SubElement(c, _q("ssd:ParameterBindings"))
            ET.SubElement(pb, _q("ssd:ParameterBinding"), {"source": f"resources/{e.name}.ssv"})
    cs = ET.SubElement(system, _q("ssd:Connections"))
    for src, dst in conns:
        (a, ap), (b, bp) = src.split(".", 1), dst.split(".", 1)
        ET.SubElement(cs, _q("ssd:Connection"), {"startElement": a, "startConnector": ap,
                                                  "endElement": b, "endConnector": bp})
    _units(root, elements)
    step = format_ns(scn.step_ns)
    de = ET.SubElement(root, _q("ssd:DefaultExperiment"), {"startTime": "0", "stopTime": repr(scn.duration_s)})
    ann = ET.SubElement(ET.SubElement(de, _q("ssd:Annotations")), _q("ssc:Annotation"),
                        {"type": "com.opensimulationplatform"})
    ET.SubElement(ET.SubElement(ann, _q("osp:Algorithm")), _q("osp:FixedStepAlgorithm"), {"baseStepSize": step})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def ssv_xml(e: Element) -> bytes:
    types = {v.name: v.type for v in e.component.model_description.modelVariables}
    units = {v.name: v.unit for v in e.component.model_description.modelVariables}
    root = ET.Element(_q("ssv:ParameterSet"), {"version": "1.0", "name": e.name})
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for name, value in e.values.items():
        kind = {"Enumeration": "Integer"}.get(types[name], types[name])
        p = ET.SubElement(params, _q("ssv:Parameter"), {"name": name})
        text = ("true" if value else "false") if kind == "Boolean" else repr(value) if kind == "Real" else str(value)
        ET.SubElement(p, _q(f"ssv:{kind}"), {"value": text, **({"unit": units[name]} if kind == "Real" and units[name]
                                                                 else {})})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def export_ssp(scn: Scenario, out: Path | str, build_dir: Path = BUILD) -> Path:
    """Write the scenario's SSP to `out` (a temporary file renamed into place)."""
    out = Path(out)
    elements, conns = system_of(scn, build_dir)
    part = out.with_name(out.name + f".{os.getpid()}.part")
    try:
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd_xml(scn, elements, conns))
            for fmu in sorted({e.component.fmu_path for e in elements}):
                z.write(fmu, f"resources/{fmu.name}")
            for e in elements:
                if e.values:
                    z.writestr(f"resources/{e.name}.ssv", ssv_xml(e))
        os.replace(part, out)
    finally:
        part.unlink(missing_ok=True)
        for e in elements:
            e.component.close()
    return out
