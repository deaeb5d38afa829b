"""Cost of the wall query: `python -m cosim.pipe.bench [--points N] [--calls K]`.

A robot-sized cloud of points walks through a horizontal-to-vertical 90 deg elbow
network; each step queries with the previous step's s as warm start, as the contact
model does. Prints microseconds per call (not a test: timings depend on the machine).
"""
from __future__ import annotations

import argparse
import timeit

import numpy as np

from .builders import elbow90_h2v, reducer_network
from .network import Network
from .segments import Elbow, Straight


def serpentine(turns: int = 50) -> Network:
    """A long network (2 * turns segments) where the warm-start window matters."""
    segs: list[Straight | Elbow] = []
    for i in range(turns):
        segs += [Straight(0.3, 0.075, 0.7), Elbow((-1) ** i * np.pi / 2, 0.1, 0.075, 0.7)]
    return Network(segs)


def _per_call(fn, calls: int, repeats: int = 5) -> float:
    """Best of `repeats` averages: the least disturbed by other load on the machine."""
    return min(timeit.repeat(fn, number=max(1, calls // repeats), repeat=repeats)) / max(
        1, calls // repeats) * 1e6


def run(points: int = 15, calls: int = 20000) -> dict[str, float]:
    out: dict[str, float] = {}
    for label, net in (("elbow90_h2v", elbow90_h2v()), ("reducer_100_65", reducer_network()),
                       ("serpentine, 100 segments", serpentine())):
        rng = np.random.default_rng(0)
        # Points spread like submodule centres along a 0.55 m robot, off the axis.
        s = np.linspace(0.0, 0.55, points) + 0.1
        lateral = rng.uniform(-0.01, 0.01, points)

        def cloud(shift: float) -> tuple[np.ndarray, np.ndarray]:
            ss = np.clip(s + shift, 0, net.total_length)
            return net.point(ss) + lateral[:, None] * net.normal(ss), ss

        p, ss = cloud(0.0)
        out[f"{label}: warm start, {points} points"] = _per_call(lambda: net.query(p, ss), calls)
        out[f"{label}: global search, {points} points"] = _per_call(lambda: net.query(p), calls)
        # A 1 m walk: 1 ms steps at 0.5 m/s, warm start from the previous answer.
        steps = [cloud(0.0005 * k)[0] for k in range(2000)]
        fallbacks = 0

        def walk() -> None:
            nonlocal fallbacks
            q = net.query(steps[0])
            fallbacks = 0
            for pk in steps:
                q = net.query(pk, q.s)
                fallbacks += int(q.fallback.sum())

        out[f"{label}: walk, warm start from previous s"] = _per_call(walk, 5, 5) / len(steps)
        out[f"{label}: walk, points needing the global fallback"] = fallbacks
        out[f"{label}: point(s), {points} values"] = _per_call(lambda: net.point(ss), calls)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.pipe.bench", allow_abbrev=False)
    ap.add_argument("--points", type=int, default=15)
    ap.add_argument("--calls", type=int, default=20000)
    ns = ap.parse_args(argv)
    for key, value in run(ns.points, ns.calls).items():
        unit = "" if "fallback" in key else " us"
        print(f"{key:60s} {value:8.1f}{unit}" if unit else f"{key:60s} {value:8d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
