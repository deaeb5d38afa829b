"""docs/scenarios.md, the scenario format, generated from the definitions the loader checks
against: cosim.scenario.SCHEMA, the pipe's keys (cosim.pipe.spec), the fault and SDO
tables (can_bus.faults, can_bus.parameters) and the actuator FMUs' parameters (their
modelDescription, with the min/max the FMUs enforce).

    python -m cosim.scenario_docs [--check]     # write docs/scenarios.md, or only compare
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from cosim import scenario as S

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "scenarios.md"
FMU_DIR = ROOT / "fmus" / "build"
EXAMPLE = "vertical_acrylic"
_TYPE = {bool: "true / false", int: "integer", str: "string", list: "list"}
SECTIONS = {
    "scenario": "The run: its name, length and communication step.",
    "robot": "The robot's build and where it starts.",
    "springs": "The fold-hinge springs: from the quasi-static design (paper Section IV) unless given.",
    "gait": "What the host commands: crawl speed, ramps, the roll.",
    "checks": "The limits of the checks (docs/cosim.md says what each check measures).",
    "can": "The emulated CAN bus between the host and the drives.",
    "expect": "The verdict each check is expected to come out with; `make cosim` fails on any other.",
}


def _type(k: S.Key) -> str:
    if k.kind is S.NUM:
        return "number"
    if k.kind is list:
        return "list of names" if k.choices else "list of 4 numbers (J1..J4)"
    return _TYPE.get(k.kind, str(k.kind)) if isinstance(k.kind, type) else str(k.kind)


def _num(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"
    return f'"{x}"' if isinstance(x, str) else str(x)


def _allowed(k: S.Key) -> str:
    if k.kind is bool:
        return "-"
    if k.choices:
        return ", ".join(f"`{c}`" for c in k.choices)
    if k.kind is S.NUM or k.kind is int or k.kind is list:
        if k.lo is None and k.hi is None:
            return "any finite"
        lo = "(-inf" if k.lo is None else f"[{_num(k.lo)}"
        hi = "inf)" if k.hi is None else f"{_num(k.hi)}]"
        return ("each in " if k.kind is list else "") + f"{lo}, {hi}"
    return "any"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def schema_tables() -> list[str]:
    out = []
    for section, keys in S.SCHEMA.items():
        out += ["", f"## [{section}]", "", SECTIONS.get(section, ""), "",
                "| key | type | unit | default | allowed | what it is |", "| --- | --- | --- | --- | --- | --- |"]
        for name, k in keys.items():
            default = "-" if k.default is None else f"`{_num(k.default)}`"
            out.append(f"| `{name}` | {_type(k)} | {k.unit or '-'} | {default} | {_allowed(k)} | {_cell(k.help)} |")
    return out


def pipe_tables() -> list[str]:
    from cosim.pipe.spec import COMMON_KEYS, PIPE_KEYS, SEGMENT_KEYS

    out = ["", "## [pipe]", "", "The pipe's centre-line and walls, segment after segment (cosim.pipe).", "",
           "| key | what it is |", "| --- | --- |"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in PIPE_KEYS.items()]
    out += ["", "### [[pipe.segment]]", "", "Every segment has "
            + ", ".join(f"`{k}` ({v})" for k, v in COMMON_KEYS.items()) + "; by type:", "",
            "| type | key | what it is |", "| --- | --- | --- |"]
    for typ, keys in SEGMENT_KEYS.items():
        out += [f"| `{typ}` | `{k}` | {_cell(v)} |" for k, v in keys.items()]
    return out


def actuator_tables(fmu_dir: Path = FMU_DIR) -> list[str]:
    from fmpy import read_model_description

    out = ["", "## [actuators.&lt;type&gt;]", "",
           "Parameters of every FMU of one actuator type, by the Modelica name; a value outside the FMU's "
           "min/max is refused (the FMUs refuse it too). Read from the built FMUs' modelDescription.", ""]
    for typ in S.ACTUATOR_TYPES:
        path = fmu_dir / f"{typ}.fmu"
        out += [f"### [actuators.{typ}]", ""]
        if not path.exists():
            out += [f"({path.name} is not built: `make fmus`)", ""]
            continue
        out += ["| parameter | unit | default | min | max | what it is |", "| --- | --- | --- | --- | --- | --- |"]
        for v in read_model_description(str(path)).modelVariables:
            if v.causality != "parameter":
                continue
            lo = "-" if v.min is None else v.min
            hi = "-" if v.max is None else v.max
            out.append(f"| `{v.name}` | {v.unit or '-'} | {v.start} | {lo} | {hi} | {_cell(v.description or '')} |")
        out.append("")
    return out


def can_tables() -> list[str]:
    from can_bus.faults import _ALLOWED, FIELD_HELP
    from can_bus.parameters import SDO_KEY_HELP

    out = ["", "## [[can.fault]]", "", "Faults injected on the bus (with `[can] enabled = true`); each kind reads "
           "only its own keys, any other is refused. Windows are half-open, [start_s, stop_s).", "",
           "| key | read by | what it is |", "| --- | --- | --- |"]
    for k, v in FIELD_HELP.items():
        kinds = ", ".join(kind for kind, fields in _ALLOWED.items() if k in fields)
        out.append(f"| `{k}` | {kinds} | {_cell(v)} |")
    out += ["", "## [[can.sdo]]", "", "Parameter writes the host makes over SDO during the run.", "",
            "| key | what it is |", "| --- | --- |"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in SDO_KEY_HELP.items()]
    return out


def markdown(fmu_dir: Path = FMU_DIR) -> str:
    example = (S.SCENARIO_DIR / f"{EXAMPLE}.toml").read_text().rstrip("\n")
    lines = [
        "# Scenario files", "",
        "Generated by `python -m cosim.scenario_docs` from the definitions the loader checks against "
        "(`cosim/scenario.py`, `cosim/pipe/spec.py`, `can_bus/faults.py`, `can_bus/parameters.py`, the "
        "actuator FMUs); do not edit by hand.", "",
        "A scenario is a TOML file: one of `cosim/scenarios/*.toml` by name, or any path "
        "(`python -m cosim run FILE.toml`). Every key is checked: an unknown key (with a did-you-mean), a "
        "wrong type or a value outside its range is refused with one line naming the file, the key and what "
        "is allowed, exit code 2. The unit column gives each number's unit (`-`: a pure number). A key left "
        "out takes its default; `-` as the default means none (what that implies is in the last column).", "",
        f"An example, `cosim/scenarios/{EXAMPLE}.toml`:", "", "```toml", example, "```", "",
        "## connections", "",
        "`connections = [\"a.y -> b.u\", ...]`, at the top of the file before any table: connections added "
        "to the assembly's, each replacing the one that fed the same input; names and units are checked "
        "against the built components.",
    ]
    lines += schema_tables() + pipe_tables() + actuator_tables(fmu_dir) + can_tables()
    lines += ["", "## Results", "",
              "A run writes `results/<scenario>/`: `results.h5` (every step; the column names and units as "
              "attributes), `results.csv` (every 50th row; `name [unit]` headers), `summary.json` (the checks, "
              "each with its value, unit, limit and where the limit comes from), `status.json`, "
              "`config.json`, `versions.json`, `can.log` and the plots."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.scenario_docs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="only compare docs/scenarios.md with the definitions")
    ns = ap.parse_args(argv)
    text = markdown()
    if ns.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT} is not what the definitions give: run python -m cosim.scenario_docs", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"written: {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
