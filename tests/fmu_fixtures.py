"""Builds the small C test FMUs of tests/c/test_fmus.c (gcc, FMPy's FMI 2.0 headers).

build_fmu(kind, directory, cs_variable_step=True, co_simulation=True) -> Path of the .fmu
"""
from __future__ import annotations

import subprocess
import uuid
import zipfile
from pathlib import Path

import fmpy

SOURCE = Path(__file__).parent / "c" / "test_fmus.c"

_TYPED = """
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration>
      <Item name="slow" value="1"/><Item name="medium" value="2"/><Item name="fast" value="3"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="real_in" valueReference="0" causality="input"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="real_out" valueReference="1" causality="output" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="int_in" valueReference="2" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="int_out" valueReference="3" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="enum_in" valueReference="4" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="enum_out" valueReference="5" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Mode"/></ScalarVariable>
    <ScalarVariable name="bool_in" valueReference="6" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="bool_out" valueReference="7" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="offset" valueReference="8" causality="parameter" variability="fixed"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="int_step" valueReference="9" causality="parameter" variability="fixed"><Integer start="1" min="-100" max="100"/></ScalarVariable>
    <ScalarVariable name="invert" valueReference="10" causality="parameter" variability="fixed"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="11" causality="parameter" variability="fixed"><String start="abc"/></ScalarVariable>
    <ScalarVariable name="label_length" valueReference="12" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="str_in" valueReference="13" causality="input" variability="discrete"><String start="hello"/></ScalarVariable>
    <ScalarVariable name="str_out" valueReference="14" causality="output" variability="discrete"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/><Unknown index="4" dependencies="3"/>
      <Unknown index="6" dependencies="5"/><Unknown index="8" dependencies="7"/>
      <Unknown index="13" dependencies=""/><Unknown index="15" dependencies="14"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1 9"/><Unknown index="4" dependencies="3 10"/>
      <Unknown index="6" dependencies="5"/><Unknown index="8" dependencies="7 11"/>
      <Unknown index="13" dependencies="12"/><Unknown index="15" dependencies="14"/>
    </InitialUnknowns>
  </ModelStructure>"""

_COUNTER = """
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <ScalarVariable name="counter" valueReference="30" causality="output" variability="discrete" initial="exact"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="limit" valueReference="31" causality="parameter" variability="fixed"><Integer start="5" min="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1"/></Outputs>
  </ModelStructure>"""

_PICKY = """
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="20" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="21" causality="input"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="h_max" valueReference="22" causality="parameter" variability="fixed"><Real start="0.1" unit="s" min="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/></Outputs>
  </ModelStructure>"""

MODELS = {"typed": ("MODEL_TYPED", _TYPED), "counter": ("MODEL_COUNTER", _COUNTER), "picky": ("MODEL_PICKY", _PICKY)}


def model_description(kind: str, identifier: str, cs_variable_step: bool = True, co_simulation: bool = True) -> str:
    body = MODELS[kind][1]
    variable = "true" if cs_variable_step else "false"
    cs = (f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="{variable}" '
          'canGetAndSetFMUstate="true"/>' if co_simulation else
          f'  <ModelExchange modelIdentifier="{identifier}"/>')
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="{kind}" '
            f'guid="{{{uuid.uuid5(uuid.NAMESPACE_URL, kind + identifier)}}}" generationTool="COCrIP-cosim tests" '
            f'variableNamingConvention="flat" numberOfEventIndicators="0">\n{cs}\n{body}\n</fmiModelDescription>\n')


def build_fmu(kind: str, directory: Path, cs_variable_step: bool = True, co_simulation: bool = True) -> Path:
    """The FMU of `kind` ('typed', 'counter', 'picky') in `directory` (built once per name)."""
    identifier = f"{kind}{'' if cs_variable_step else '_fixed'}{'' if co_simulation else '_me'}"
    fmu = Path(directory) / f"{identifier}.fmu"
    if fmu.exists():
        return fmu
    so = Path(directory) / f"{identifier}.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-shared", "-fPIC",
                    f"-D{MODELS[kind][0]}", f"-I{headers}", str(SOURCE), "-o", str(so), "-lm"],
                   check=True, capture_output=True, text=True)
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", model_description(kind, identifier, cs_variable_step, co_simulation))
        z.write(so, f"binaries/{fmpy.platform}/{identifier}.so")
    return fmu
