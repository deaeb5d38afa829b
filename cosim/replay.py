"""A recorded CAN log replayed against a scenario: `python -m cosim replay LOG --scenario S`.

The scenario is built with CAN enabled, the log's host frames take the live host's place
on the network (can_bus.replay.plan), the co-simulation runs, and the drives' feedback is
compared with the log's (can_bus.replay.report; the module doc there says how frames are
placed in time and compared).
"""
from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from can_bus import dbc
from can_bus import replay as can_replay
from can_bus.busload import ConfigError
from can_bus.network import CanNetwork
from can_bus.replay import LogFrame, ReplayError
from cosim.assembly import build
from cosim.master import Master
from cosim.master.results import write_json
from cosim.run import CSV_EVERY
from cosim.run_dir import run_dir
from cosim.scenario import Scenario, ScenarioError, load


@dataclass
class ReplayResult:
    """A replay: the report (as in replay.json), the run's recorded arrays, the network."""

    report: dict[str, Any]
    data: dict[str, np.ndarray] = field(repr=False)
    network: CanNetwork = field(repr=False)
    recorded: list[LogFrame] = field(repr=False, default_factory=list)

    @property
    def ok(self) -> bool:
        return self.report["ok"]


def _with_can(scenario: Scenario | str | Path) -> Scenario:
    try:
        scn = scenario if isinstance(scenario, Scenario) else load(scenario)
    except ScenarioError as exc:
        raise ReplayError(str(exc)) from None
    return scn.replace("can", enabled=True)


def replay(log: str | Path, scenario: Scenario | str | Path, *, out_dir: str | Path | None = None,
           tolerance: Sequence[str | float] | None = None, duration_s: float | None = None,
           offset_s: float | None = None) -> ReplayResult:
    """Replay the host frames of `log` against `scenario` (a name, a path or a Scenario;
    CAN is enabled for the replay) and compare the drives' feedback. duration_s: simulated
    time (default: to the end of the control period of the log's last frame, at most the
    scenario's duration); offset_s: subtracted from the log's timestamps (None: the time
    origin the log itself gives). out_dir: replay.json, the model's can.log and the run's
    results go there (None: nothing written). Raises ReplayError."""
    _, rules = can_replay.parse_tolerances(tolerance)   # bad tolerances before anything is built
    can_replay.check_tolerance_patterns(rules, dbc.load_database())
    scn = _with_can(scenario)
    stamped = can_replay.read_stamped(log, offset_s)   # the log's errors before the (slower) build
    try:
        asm = build(scn)
    except (ScenarioError, ConfigError) as exc:
        raise ReplayError(f"scenario {scn.name}: {exc}") from None
    net = asm.can
    assert net is not None   # CAN is enabled above
    p = can_replay.plan(log, stamped, net, scn.name, scn.step_ns, int(round(scn.duration_s * 1e9)),
                        duration_s, offset_s)
    gauss_seidel = scn.scenario.order == "gauss-seidel"
    # a run's directory: never one of others' files, one writer at a time
    with run_dir(Path(out_dir)) if out_dir is not None else contextlib.nullcontext() as out:
        try:
            master = Master(asm.components, asm.connections, step_ns=scn.step_ns, order=scn.scenario.order,
                            fixed_inputs=asm.fixed_inputs, host=asm.host,
                            gauss_seidel_order=asm.order if gauss_seidel else None)
            with master:
                res = master.run(p.stop_ns, out_dir=out, csv_every=CSV_EVERY, tqdm=False,
                                 config={"scenario": scn.tables(), "replay_of": str(log)})
        except ConfigError as exc:
            raise ReplayError(f"scenario {scn.name}: {exc}") from None
        report = can_replay.report(p, net, scn.name, tolerance)
        if out is not None:
            write_json(out / "replay.json", report)
            net.write_log(out / "can.log")
    return ReplayResult(report, res.data, net, p.recorded)
