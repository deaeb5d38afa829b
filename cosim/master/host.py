"""The host-controller seam.

Until the CAN network exists, a host controller is a plain callable

    host(t_ns, outputs) -> {'component.input': value, ...}   (or None: keep the last values)

that the master calls before the steps at the times it asks for (every communication
step, or every `period_ns`), then holds its setpoints until the next call. `outputs` is
a SignalView: outputs['drive'] is that component's output array (read-only, ordered as
its `outputs`), outputs['drive.w_out'] one value.

Later the CAN network becomes a Component whose outputs (decoded RPDO setpoints) are
connected to the same inputs; the host controller then moves inside it as a bus node,
and these inputs change from host-driven to connected without touching the FMUs.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import did_you_mean

HostFunction = Callable[[int, "SignalView"], "Mapping[str, float] | Sequence[float] | None"]


class SignalView(Mapping):
    """Read-only named access to the master's current outputs (no copies)."""

    def __init__(self, signals: np.ndarray, components: Sequence, out_slices: Sequence[slice],
                 output_index: Mapping[str, int]):
        self._signals = signals
        self._arrays: dict[str, np.ndarray] = {}
        for c, sl in zip(components, out_slices):
            view = signals[sl]
            view.flags.writeable = False
            self._arrays[c.name] = view
        self._index = dict(output_index)

    def __getitem__(self, key: str):
        a = self._arrays.get(key)
        if a is not None:
            return a
        i = self._index.get(key)
        if i is None:
            raise KeyError(f"no component or output '{key}'"
                           + did_you_mean(key, list(self._arrays) + list(self._index), "name"))
        return float(self._signals[i])

    def __iter__(self) -> Iterator[str]:
        return iter(self._arrays)

    def __len__(self) -> int:
        return len(self._arrays)

    def value(self, name: str) -> float:
        """One output 'component.port'."""
        return float(self._signals[self._index[name]])


@dataclass
class HostController:
    """A host callable with the inputs it drives and how often it runs.

    inputs: the 'component.input' names it sets (validated before the run; they must not
    also be connected). period_ns: None = before every communication step; otherwise
    every period_ns from the start time (a multiple of the communication step)."""

    function: HostFunction
    inputs: Sequence[str]
    period_ns: int | None = None

    def __call__(self, t_ns: int, outputs: SignalView):
        return self.function(t_ns, outputs)
