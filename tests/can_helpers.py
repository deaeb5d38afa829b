"""A short co-simulation over the CAN bus, for the tests of its traffic."""
from __future__ import annotations

import tomllib
from pathlib import Path

from cosim import scenario as S
from cosim.assembly import Assembly, build
from cosim.master import Master


def short_can_run(name: str, duration_s: float) -> Assembly:
    """Run scenario `name` for duration_s with the bus on; the assembly (its network holds
    the traffic) after the run."""
    doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
    doc["scenario"]["duration_s"] = duration_s
    doc["can"] = {"enabled": True}
    scn = S.parse(doc, Path(f"{name}.toml"))
    asm = build(scn)
    master = Master(asm.components, asm.connections, step_ns=scn.step_ns, order=scn.scenario.order,
                    fixed_inputs=asm.fixed_inputs, host=asm.host)
    with master:
        master.run(int(round(duration_s * 1e9)))
    return asm
