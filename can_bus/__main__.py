"""`python -m can_bus COMMAND`: bus load of a configuration, DBC and EDS regeneration,
fuzzing of the drive nodes."""
from __future__ import annotations

import argparse
import sys

from can_bus import busload, dbc
from cosim.command import finish_parsers, run_handler


def _load(ns: argparse.Namespace) -> int:
    try:
        cfg = busload.load_config(ns.config) if ns.config else busload.BusConfig()
        # Flags given on the command line override the file.
        over = {k: v for k, v in (("bitrate", ns.bitrate), ("buses", ns.buses)) if v is not None}
        if ns.rate is not None:
            over["rates_hz"] = tuple(ns.rate)
        if ns.heartbeat_ms is not None:
            over["heartbeat_s"] = ns.heartbeat_ms / 1000.0
        if over:
            bus_of = cfg.bus_of if over.get("buses", cfg.buses) == cfg.buses else None
            cfg = busload.BusConfig(**{**cfg.__dict__, **over, "bus_of": bus_of})
        if ns.nodes is not None:
            cfg = cfg.with_first(ns.nodes)
    except busload.ConfigError as exc:
        print(f"error: bad CAN configuration: {exc}", file=sys.stderr)
        return 2
    loads = busload.bus_loads(cfg)
    print(busload.format_report(loads, cfg))
    try:
        for w in busload.check(loads):
            print(f"warning: {w}", file=sys.stderr)
    except busload.BusOverload as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _generated(check: bool, where: object, up_to_date, write, how: str) -> int:
    """A generated file set: report whether it is what its source gives, or write it."""
    if check:
        same = up_to_date()
        print(f"{where}: {'up to date' if same else f'differs from {how}'}")
        return 0 if same else 1
    for p in write():
        print(p)
    return 0


def _dbc(ns: argparse.Namespace) -> int:
    return _generated(ns.check, dbc.DBC_PATH, dbc.dbc_up_to_date, lambda: [dbc.write_dbc()],
                      "can_bus/dbc.py (run python -m can_bus dbc)")


def _eds(ns: argparse.Namespace) -> int:
    from can_bus import eds

    return _generated(ns.check, eds.EDS_DIR, eds.eds_up_to_date, eds.write_eds,
                      "the drives (run python -m can_bus eds)")


def _fuzz(ns: argparse.Namespace) -> int:
    from can_bus import fuzz

    res = fuzz.fuzz(ns.frames, ns.seed)
    print(fuzz.format_report(res))
    return 0 if res.ok else 1


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m can_bus", allow_abbrev=False, description="COCrIP CAN bus tools")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)
    p = sub.add_parser("load", allow_abbrev=False, help="bus load per bus and control rate",
                       description="Frames/s, bits per frame (worst-case and typical stuffing), utilization "
                                   "and the highest safe rate per bus. Exit 2 above 100 % (or on a bad "
                                   "configuration), a warning above 70 %.")
    p.add_argument("--config", metavar="FILE.toml", help="bitrate, buses, rate_hz, heartbeat_ms, [nodes], [bus_of]")
    p.add_argument("--nodes", type=int, help="use the first N drives in node-ID order (default: all 15)")
    p.add_argument("--rate", type=float, nargs="+", metavar="HZ", help="control rate(s) in Hz (default 100)")
    p.add_argument("--bitrate", type=int, help="bit/s (default 1000000)")
    p.add_argument("--buses", type=int, choices=(1, 2), help="number of buses (default 1)")
    p.add_argument("--heartbeat-ms", type=float, help="heartbeat period per drive (default 100 ms, 0: none)")
    p.set_defaults(handler=_load)
    p = sub.add_parser("dbc", allow_abbrev=False, help="write can_bus/cocrip.dbc from can_bus/dbc.py")
    p.add_argument("--check", action="store_true", help="only report whether the file is up to date")
    p.set_defaults(handler=_dbc)
    p = sub.add_parser("eds", allow_abbrev=False, help="write can_bus/eds/<kind>.eds, the drives' object "
                                                     "dictionaries as CANopen EDS files")
    p.add_argument("--check", action="store_true", help="only report whether the files are up to date")
    p.set_defaults(handler=_eds)
    p = sub.add_parser("fuzz", allow_abbrev=False, help="random frames into the drive nodes",
                       description="Feed seeded random frames (NMT, SYNC, RPDOs, SDO, random IDs, DLC and "
                                   "bytes) into the 15 drive nodes; exit 1 if any raised or left a valid "
                                   "CiA 402 state.")
    p.add_argument("--frames", type=_whole(1, 10**8), default=100_000, help="number of frames, 1 .. 1e8 (default "
                                                                         "100000)")
    p.add_argument("--seed", type=_whole(0, 2**32 - 1), default=0, help="generator seed, 0 .. 2^32-1 (default 0)")
    p.set_defaults(handler=_fuzz)
    finish_parsers(ap)
    return ap


def _whole(lo: int, hi: int):
    """argparse type: a whole number in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is outside the allowed range {lo} .. {hi}")
        return value
    return parse


def main(argv: list[str] | None = None) -> int:
    return run_handler(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
