"""Seeded fuzzing of the drive nodes: random frames, none of which may crash a drive or
leave it outside the CiA 402 states.

Frames are drawn from what the drives listen to and around it: NMT (valid and invalid
commands, any node), SYNC (with and without data), RPDO1/RPDO2/SDO of the nodes and of
absent nodes, random identifiers in the drives' COB-ID range, random DLC 0..8 and bytes;
about a third are well-formed RPDOs with the usual controlwords so that the state
machines travel through their states. The clock advances 1 ms per frame and each
node's watchdog runs on it. After every frame each node is checked: a valid state, a
statusword that shows that state, a finite command within its limits.
"""
from __future__ import annotations

import math
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from can_bus import dbc, sdo
from can_bus.cia402 import DriveNode, drive_nodes
from can_bus.cia402_words import CONTROLWORD_NAMES, State, state_of_statusword
from can_bus.protocol import NMT_ID, RPDO1_BASE, RPDO2_BASE, SYNC_ID, NMTCommand, NMTState
from cosim.numbers import is_whole

_CW = list(CONTROLWORD_NAMES) + [0x000B, 0x000D, 0x0080, 0x008F, 0x000F]
_NEXT_CW = {State.SWITCH_ON_DISABLED: 0x06, State.READY_TO_SWITCH_ON: 0x07, State.SWITCHED_ON: 0x0F,
            State.OPERATION_ENABLED: 0x0F, State.QUICK_STOP_ACTIVE: 0x02, State.FAULT: 0x80}


@dataclass
class FuzzResult:
    frames: int
    seed: int
    wall_s: float
    outcomes: Counter = field(default_factory=Counter)   # Rx name (or 'sdo') -> frames
    states: Counter = field(default_factory=Counter)     # state seen after a frame -> count
    failures: list[str] = field(default_factory=list)    # the first few problems found

    @property
    def ok(self) -> bool:
        return not self.failures

    def report(self) -> dict[str, Any]:
        return {"frames": self.frames, "seed": self.seed, "ok": self.ok, "wall_s": self.wall_s,
                "frames_per_s": self.frames / self.wall_s if self.wall_s > 0 else math.nan,
                "outcomes": dict(sorted(self.outcomes.items())), "states": dict(sorted(self.states.items())),
                "failures": self.failures}


def _frame(rng: np.random.Generator, node_ids: list[int], nodes: dict[int, DriveNode]) -> tuple[int, bytes]:
    r = rng.random()
    nid = int(rng.choice(node_ids)) if rng.random() < 0.9 else int(rng.integers(1, 128))
    if r < 0.03:  # NMT: mostly start, the other commands and garbage now and then
        cmd = (int(NMTCommand.START) if rng.random() < 0.6 else int(rng.choice([int(c) for c in NMTCommand]))
               if rng.random() < 0.8 else int(rng.integers(0, 256)))
        tgt = int(rng.choice([0, nid]))
        n = 2 if rng.random() < 0.85 else int(rng.integers(0, 9))
        return NMT_ID, bytes([cmd, tgt] + rng.integers(0, 256, max(n - 2, 0)).tolist())[:n]
    if r < 0.25:
        n = 0 if rng.random() < 0.9 else int(rng.integers(1, 9))
        return SYNC_ID, bytes(rng.integers(0, 256, n).tolist())
    if r < 0.55 and nid in nodes:  # a well-formed RPDO with a usual controlword
        node = nodes[nid]
        msg = node.rpdo2 if node.rpdo2 is not None and rng.random() < 0.5 else node.rpdo1
        sig = msg.signals[1]
        lo, hi = cast(float, sig.minimum), cast(float, sig.maximum)  # every DBC signal has a range
        value = float(rng.uniform(lo, hi)) if rng.random() < 0.9 else 0.0
        # mostly the word that moves the drive on (so every state is reached), else any usual one
        cw = _NEXT_CW.get(node.state, 0x0F) if rng.random() < 0.7 else int(rng.choice(_CW))
        return msg.frame_id, bytes(msg.encode({"Controlword": cw, sig.name: value}, strict=False))
    if r < 0.65:
        return sdo.SDO_RX_BASE + nid, bytes(rng.integers(0, 256, int(rng.integers(0, 9))).tolist())
    if r < 0.8:
        base = int(rng.choice([RPDO1_BASE, RPDO2_BASE]))
        return base + nid, bytes(rng.integers(0, 256, int(rng.integers(0, 9))).tolist())
    # anything in the drives' range (EMCY .. SDO rx, heartbeat)
    return int(rng.integers(0x080, 0x780)), bytes(rng.integers(0, 256, int(rng.integers(0, 9))).tolist())


def _check(node: DriveNode) -> str | None:
    st = node.state
    if not isinstance(st, State):
        return f"state {st!r} is not a CiA 402 state"
    sw = node.statusword()
    if state_of_statusword(sw) is not st:
        return f"statusword 0x{sw:04X} shows {state_of_statusword(sw)}, the drive is in {st}"
    if node.nmt_state is not None and node.nmt_state not in NMTState:
        return f"NMT state {node.nmt_state!r}"
    cmd = node.command()
    if not math.isfinite(cmd.setpoint):
        return f"command {cmd} not finite"
    idx = {8: 0x607A, 9: 0x60FF, 10: 0x6071}[int(cmd.mode)]
    if cmd.energised and idx != 0x607A:
        lo, hi = node._limits(idx)
        if not lo - 1e-9 <= cmd.setpoint <= hi + 1e-9:
            return f"command {cmd.setpoint:g} outside [{lo:g}, {hi:g}]"
    if not cmd.energised and cmd.setpoint != 0.0:
        return f"de-energised command {cmd.setpoint:g} != 0"
    return None


def fuzz(frames: int = 5000, seed: int = 0, max_failures: int = 10) -> FuzzResult:
    """Feed `frames` (>= 1) random frames into the 15 default drive nodes; seed >= 0."""
    for name, v, lo in (("frames", frames, 1), ("seed", seed, 0)):
        if not is_whole(v) or v < lo:
            raise ValueError(f"fuzz: {name} must be a whole number >= {lo}, got {v!r}")
    rng = np.random.default_rng(seed)
    db = dbc.build_database()
    by_id = {n.node_id: n for n in drive_nodes(db).values()}
    ids = sorted(by_id)
    for n in by_id.values():
        n.boot()
    res = FuzzResult(frames, seed, 0.0)
    t0 = time.perf_counter()
    t_ns = 0
    for k in range(frames):
        t_ns += 1_000_000
        fid, data = _frame(rng, ids, by_id)
        for node in by_id.values():
            try:
                if fid & 0x780 == sdo.SDO_RX_BASE and fid != sdo.SDO_RX_BASE + node.node_id:
                    continue
                if fid & 0x780 == sdo.SDO_RX_BASE:
                    sdo.serve(node.od, data)
                    res.outcomes["sdo"] += 1
                else:
                    res.outcomes[node.receive(fid, data, t_ns).name] += 1
                if rng.random() < 0.002:  # a drive fault now and then (Fault states, fault reset)
                    node.raise_fault(0x2310)
                if rng.random() < 0.05:  # the model's actual values, sometimes extreme
                    node.set_actuals(position=float(rng.normal(0, 2)), velocity=float(rng.normal(0, 20)),
                                     torque=float(rng.normal(0, 1)), current=float(rng.normal(0, 3)))
                node.watchdog(t_ns)
                node.outbox.clear()
                why = _check(node)
            except Exception:  # the finding itself: record it with the frame that caused it
                why = "exception: " + traceback.format_exc(limit=3).strip().replace("\n", " | ")
            if why is not None and len(res.failures) < max_failures:
                res.failures.append(f"frame {k} 0x{fid:03X} [{len(data)}] {data.hex()} -> node {node.node_id}: {why}")
            res.states[node.state.value if isinstance(node.state, State) else repr(node.state)] += 1
    res.wall_s = time.perf_counter() - t0
    return res


def format_report(res: FuzzResult) -> str:
    r = res.report()
    lines = [f"fuzz: {r['frames']} frames (seed {r['seed']}) into 15 drive nodes in {r['wall_s']:.1f} s: "
             + ("no exception, every state valid" if res.ok else f"{len(res.failures)} problem(s)")]
    lines.append("  outcomes (frame x node): " + ", ".join(f"{k} {v}" for k, v in r["outcomes"].items()))
    lines.append("  states after a frame:    " + ", ".join(f"{k} {v}" for k, v in r["states"].items()))
    lines += [f"  FAIL {f}" for f in res.failures]
    return "\n".join(lines)
