"""Optional communication-step control: error estimate by step doubling, with rollback.

From t with step H the master saves every component's state, takes one step of H,
restores, and takes two steps H/2 (those are kept). The difference of the chosen outputs
between the two results estimates the coupling error of the halved steps; with inputs
held over a step (zero-order hold) that local error is O(H^2), so the next step is
scaled by safety * err^(-1/2), within [shrink_min, grow_max] and [h_min, h_max].

Steps are integer nanoseconds, multiples of 2 * `quantum_ns` (so that both halves and
every communication point sit on the quantum grid), and never cross the end of the run
or a host-controller call time. When the remaining interval is shorter than two
steps it is cut into two near-equal steps rather than a full step and a sliver.

The host controller runs once per communication point (a rejected step does not call it
again at the same time) and is not rolled back; components are.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigurationError, did_you_mean


@dataclass
class StepControl:
    """Settings of the step-size control (all times integer ns).

    outputs: 'component.port' outputs the error is measured on (None: all outputs).
    atol: absolute tolerance, one number or per output (others get `atol_default`)."""

    h_min_ns: int
    h_max_ns: int
    rtol: float = 1e-3
    atol: float | Mapping[str, float] = 1e-6
    outputs: Sequence[str] | None = None
    h_start_ns: int | None = None
    quantum_ns: int = 1_000
    safety: float = 0.9
    grow_max: float = 2.0
    shrink_min: float = 0.2
    atol_default: float = 1e-6
    #: filled in by validate: indices into the master's signal vector and the tolerances
    _index: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp), init=False, repr=False)
    _atol: np.ndarray = field(default_factory=lambda: np.empty(0), init=False, repr=False)
    _h_start: int = field(default=0, init=False, repr=False)

    def validate(self, output_index: Mapping[str, int], step_ns: int) -> None:
        problems = []
        for k in ("h_min_ns", "h_max_ns", "quantum_ns"):
            v = getattr(self, k)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                problems.append(f"step control: {k} must be a positive integer number of ns, got {v!r}")
        if problems:
            raise ConfigurationError(problems)
        if self.h_min_ns > self.h_max_ns:
            problems.append(f"step control: h_min_ns {self.h_min_ns} > h_max_ns {self.h_max_ns}")
        for k in ("h_min_ns", "h_max_ns"):
            if getattr(self, k) % (2 * self.quantum_ns):
                problems.append(f"step control: {k} {getattr(self, k)} is not a multiple of 2 * quantum_ns "
                                f"= {2 * self.quantum_ns} (each step is halved on the quantum grid)")
        if not (self.rtol >= 0 and math.isfinite(self.rtol)):
            problems.append(f"step control: rtol must be >= 0, got {self.rtol!r}")
        if not (0 < self.safety <= 1 and 0 < self.shrink_min < 1 < self.grow_max):
            problems.append("step control: need 0 < safety <= 1 and 0 < shrink_min < 1 < grow_max")
        names = list(output_index) if self.outputs is None else list(self.outputs)
        for n in names:
            if n not in output_index:
                problems.append(f"step control: unknown output '{n}'" + did_you_mean(n, output_index, "output"))
        atol_map = self.atol if isinstance(self.atol, Mapping) else {}
        for n in atol_map:
            if n not in names:
                problems.append(f"step control: atol given for '{n}', which is not an error-controlled output")
        if problems:
            raise ConfigurationError(problems)
        self._index = np.array([output_index[n] for n in names], dtype=np.intp)
        if isinstance(self.atol, Mapping):
            self._atol = np.array([float(atol_map.get(n, self.atol_default)) for n in names])
        else:
            self._atol = np.full(len(names), float(self.atol))
        if np.any(self._atol < 0) or (self.rtol == 0 and np.any(self._atol == 0)):
            raise ConfigurationError("step control: tolerances must be >= 0 and not all zero")
        if self.h_start_ns is not None and (not isinstance(self.h_start_ns, int) or self.h_start_ns <= 0):
            raise ConfigurationError(f"step control: h_start_ns must be a positive integer, got {self.h_start_ns!r}")
        self._h_start = self.clamp(step_ns if self.h_start_ns is None else self.h_start_ns)

    @property
    def signal_index(self) -> np.ndarray:
        """Where the error-controlled outputs sit in the master's signal vector."""
        return self._index

    @property
    def first_step_ns(self) -> int:
        """The first step tried (h_start_ns, else the master's step, within the limits)."""
        return self._h_start

    # -- the step-size arithmetic (integers) ----------------------------------------------
    def quantize(self, h_ns: float) -> int:
        unit = 2 * self.quantum_ns
        return int(h_ns // unit) * unit

    def clamp(self, h_ns: float) -> int:
        return min(self.h_max_ns, max(self.h_min_ns, self.quantize(h_ns)))

    def fit(self, h_ns: int, remaining_ns: int) -> int:
        """The step to take when `remaining_ns` are left before the next fixed point."""
        if remaining_ns <= h_ns:
            return remaining_ns
        if remaining_ns < 2 * h_ns:
            unit = 2 * self.quantum_ns
            half = -(-remaining_ns // 2)
            q = -(-half // unit) * unit
            return q if q < remaining_ns else remaining_ns
        return h_ns

    def error(self, fine: np.ndarray, coarse: np.ndarray) -> float:
        """Weighted max norm of the difference (<= 1 means accept)."""
        scale = self._atol + self.rtol * np.maximum(np.abs(fine), np.abs(coarse))
        with np.errstate(invalid="ignore", divide="ignore"):
            e = np.abs(fine - coarse) / scale
        if e.size == 0:
            return 0.0
        m = float(np.max(e))
        return m if math.isfinite(m) else math.inf

    def next_step(self, h_taken_ns: int, h_planned_ns: int, err: float, accepted: bool) -> int:
        """The step to plan next, from the error `err` of a step of h_taken_ns.

        h_planned_ns is the step that was planned before `fit` shortened it to reach a
        fixed point; an accepted short step must not shrink the plan."""
        ideal = math.inf if err == 0.0 else (0.0 if not math.isfinite(err)
                                              else h_taken_ns * self.safety * err ** -0.5)
        h_new = max(min(h_taken_ns * self.grow_max, ideal), h_taken_ns * self.shrink_min)
        if accepted and h_taken_ns < h_planned_ns:
            h_new = max(h_new, h_planned_ns)
        if not accepted:
            h_new = min(h_new, h_taken_ns - 2 * self.quantum_ns)
        return self.clamp(h_new)
