"""The contact forces of a run against the statics of the same robot."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.design.chain import LOADED_N

from .blocks import Block, _cols

# -- forces against the quasi-static model ----------------------------------------------

class ContactForces:
    """Each module's own-wall normal force in steady straight-pipe crawling against the
    quasi-static model of the same robot in the same pipe: the free chain (cosim.design.
    passage.straight_crawl) with the same modules, contacts, springs and hinge loops, so that
    the hinges' compliance and a submodule that lifts are in both, and with the traction
    the run's contacts pushed with (how identical velocity-controlled tracks share the
    traction is not fixed by statics, and its moments about the hinges move the normals;
    what the equilibrium needs beyond it is added evenly). Normals only are checked. Beside them, the
    friction each contact uses (|F| / mu N, its mean and largest over the window's loaded
    samples) and how much of the window it slid.

    The blocks' qs carries per row the (D, direction, mu) of the pipe under the robot
    ('pipe', NaN outside the window); reference(pipe, split) gives the model's answer
    (module_normal, use, ok). Errors are relative to the quasi-static force or to scale_N,
    whichever is larger (a module's share of the robot's weight)."""

    def __init__(self, names, scale_N: float, tol: float, reference: Any = None):
        self.modules = {f"M{i}": {w: [c[:-1] for c in _cols(names, f".{w}.N", f"robot.M{i}.")] for w in ("own", "opp")}
                        for i in (1, 2, 3)}
        self.contacts = [c for m in self.modules.values() for c in m["own"]]
        self.opposite = [c for m in self.modules.values() for c in m["opp"]]
        self.columns = [c + k for m in self.modules.values() for w in m.values() for c in w for k in ("N", "F")]
        self.columns += [c + "slide" for c in self.contacts]
        self.scale, self.tol, self.reference = scale_N, tol, reference
        n = len(self.contacts)
        self.pipes: dict[tuple, dict[str, Any]] = {}       # per pipe: rows, sums of N and F per contact
        self.use_sum, self.use_max, self.use_rows = np.zeros(n), np.zeros(n), np.zeros(n)
        self.slid = np.zeros(n)
        self.rows, self.window_s = 0, 0.0

    def update(self, b: Block) -> None:
        if not np.any(b.window):
            return
        self.window_s += float(np.sum(b.dt[b.window]))
        pipe = np.asarray(b.qs["pipe"])[b.window]
        N = np.array([b.data[c + "N"][b.window] for c in self.contacts])
        F = np.array([b.data[c + "F"][b.window] for c in self.contacts])
        opp = np.array([b.data[c + "N"][b.window] for c in self.opposite])
        for key in {tuple(k) for k in pipe.round(9).tolist()}:
            rows = np.all(pipe.round(9) == key, axis=1)
            acc = self.pipes.setdefault(key, {"rows": 0, "N": 0.0, "F": 0.0, "opp": 0.0})
            acc["rows"] += int(np.count_nonzero(rows))
            acc["N"] = acc["N"] + N[:, rows].sum(axis=1)
            acc["F"] = acc["F"] + F[:, rows].sum(axis=1)
            acc["opp"] = acc["opp"] + opp[:, rows].sum(axis=1)
        mu = pipe[:, 2]
        loaded = N > LOADED_N
        use = np.where(loaded, np.abs(F) / np.maximum(mu * N, 1e-300), 0.0)
        self.use_sum += use.sum(axis=1)
        self.use_rows += loaded.sum(axis=1)
        self.use_max = np.maximum(self.use_max, use.max(axis=1, initial=0.0))
        self.slid += np.sum((np.array([b.data[c + "slide"][b.window] for c in self.contacts]) > 0.5) & loaded, axis=1)
        self.rows += int(np.count_nonzero(b.window))

    def _per_module(self, per_contact: np.ndarray) -> np.ndarray:
        k = 0
        out = []
        for m in self.modules.values():
            out.append(float(np.sum(per_contact[k:k + len(m["own"])])))
            k += len(m["own"])
        return np.array(out)

    def friction_use(self) -> dict[str, Any]:
        """Per contact: the friction it used in the window, and where it saturates."""
        names = [c[len("robot."):-len(".own.")] for c in self.contacts]
        mean = np.divide(self.use_sum, self.use_rows, out=np.zeros_like(self.use_sum), where=self.use_rows > 0)
        worst = int(np.argmax(self.use_max))
        saturates = names[worst] if self.use_max[worst] >= 1 - 1e-6 else None
        return {"mean": dict(zip(names, mean.round(4).tolist())),
                "max": dict(zip(names, self.use_max.round(4).tolist())),
                "slid_fraction": dict(zip(names, (self.slid / max(self.rows, 1)).round(4).tolist())),
                "margin": float(1.0 - self.use_max[worst]), "saturates": saturates,
                "note": "|F| / (mu N) of each own-wall contact over the window's loaded samples; margin: 1 - the "
                        "largest; slid_fraction: share of the window it slid (bristle saturated)"}

    def _compare(self) -> tuple[dict[str, np.ndarray], str | None]:
        """Row-weighted means of the run and of the model over the window's pipes."""
        sums = {k: np.zeros(3) for k in ("normal", "traction", "opposite", "qs_normal", "design_normal")}
        use = 0.0
        for key, acc in self.pipes.items():
            n = acc["rows"]
            split = acc["F"] / n
            ref = self.reference(key, tuple(split.tolist()))
            if not ref.ok:
                D, direction, _ = key
                return sums, (f"in the {D * 1e3:g} mm pipe heading {math.degrees(direction):g} deg the free chain "
                              f"finds no steady crawl with the run's traction split ({ref.message})")
            sums["normal"] += self._per_module(acc["N"])
            sums["traction"] += self._per_module(acc["F"])
            sums["opposite"] += self._per_module(acc["opp"])
            sums["qs_normal"] += ref.module_normal * n
            design = self.reference(key, None)
            sums["design_normal"] += (design.module_normal if design.ok else np.nan) * n
            use += ref.use * n
        out = {k: v / self.rows for k, v in sums.items()}
        out["use"] = np.array(use / self.rows)
        return out, None

    def result(self) -> dict[str, Any]:
        base = {"unit": "relative", "limit": self.tol,
                "limit_source": "[checks] contact_force_tolerance, against cosim.design.passage.straight_crawl "
                                "(the same robot's free-chain statics in the same pipe, with the run's traction split)"}
        if not self.rows:
            return {"passed": False, "value": None, **base, "note": "no steady crawling in straight pipe to compare"}
        mean, why_not = self._compare()
        if why_not is not None:
            return {"passed": False, "value": None, **base, "cause": why_not, "note": why_not}
        err = np.abs(mean["normal"] - mean["qs_normal"]) / np.maximum(np.abs(mean["qs_normal"]), self.scale)
        worst = int(np.argmax(err))
        out = {"passed": bool(err[worst] <= self.tol), "value": float(err[worst]), **base, "module": f"M{worst + 1}",
               "window_s": self.window_s,
               "dynamic_normal_N": mean["normal"].tolist(), "quasi_static_normal_N": mean["qs_normal"].tolist(),
               "relative_error_normal": err.tolist(), "error_scale_N": self.scale,
               "opposite_wall_normal_N": mean["opposite"].tolist(),
               "design_normal_N": mean["design_normal"].tolist(),
               "traction": {"dynamic_N": mean["traction"].tolist(),
                            "share": (mean["traction"] / max(float(np.abs(mean["traction"]).sum()), 1e-12)).tolist(),
                            "statics_added_use": float(mean["use"]),
                            "note": "the run's traction per module and its share of the modules' |traction| "
                                    "together; statics_added_use: the share of "
                                    "every contact's friction the statics adds to the run's split to balance the "
                                    "robot (0: the run's tractions are what holds it)"},
               "friction_use": self.friction_use(),
               "note": "mean own-wall normal force per module (M1..M3) in steady crawling in straight pipe vs the "
                       "free chain's statics of the same robot there, with the run's traction split; "
                       "design_normal_N: the same statics with every contact using the same share of its friction "
                       "(the design's assumption), a diagnostic"}
        if not out["passed"]:
            out["cause"] = (f"M{worst + 1} presses its wall with {mean['normal'][worst]:.3g} N where the statics of "
                            f"the same robot with the same tractions give {mean['qs_normal'][worst]:.3g} N")
        return out


def contact_forces(data, window: np.ndarray, qs: dict[str, Any], scale_N: float, tol: float,
                   reference: Any) -> dict[str, Any]:
    """ContactForces over whole arrays."""
    c = ContactForces(data, scale_N, tol, reference)
    c.update(Block.whole(data, data["time_s"], window, qs))
    return c.result()
