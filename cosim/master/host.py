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
from typing import TYPE_CHECKING

import numpy as np

from .errors import ComponentError, ConfigurationError, did_you_mean

if TYPE_CHECKING:
    from .connections import Wiring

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


class HostInputs:
    """Where the host's setpoints go: each host input's slot in the master's signals.

    declared: the host's inputs were listed up front, so a setpoint for another input is
    refused; otherwise an unconnected input a mapping names becomes a host input."""

    def __init__(self, wiring: Wiring, *, declared: bool):
        self.wiring, self.declared = wiring, declared
        self.slots = {n: wiring.slot_index[n] for n in wiring.host_inputs}
        self.slot_array = np.array([self.slots[n] for n in wiring.host_inputs], dtype=np.intp)

    def __contains__(self, name: object) -> bool:
        return name in self.slots

    def write(self, setpoints: Mapping[str, float] | Sequence[float], signals: np.ndarray, t: int) -> None:
        """The setpoints of a host call at t into the signals."""
        if isinstance(setpoints, Mapping):
            slots = self.slots
            for name, value in setpoints.items():
                j = slots.get(name)
                if j is None:
                    j = self._resolve(name, t)
                signals[j] = value
            return
        values = np.asarray(setpoints, dtype=float)
        if values.shape != self.slot_array.shape:
            raise ComponentError(f"the host controller returned {values.shape[0] if values.ndim else 1} values at "
                                 f"t = {t / 1e9:.9g} s for {len(self.slot_array)} host inputs "
                                 f"{list(self.wiring.host_inputs)}", component="host", time_s=t / 1e9)
        signals[self.slot_array] = values

    def _resolve(self, name: str, t: int) -> int:
        w = self.wiring
        where = f"the host controller set '{name}' at t = {t / 1e9:.9g} s"
        if self.declared:
            raise ConfigurationError(f"{where}, which is not in its declared inputs"
                                     + did_you_mean(name, w.host_inputs, "host input"))
        if name not in w.input_index:
            raise ConfigurationError(f"{where}: no such input" + did_you_mean(name, w.input_index, "input"))
        if name in w.driven_by:
            raise ConfigurationError(f"{where}, but it is connected from '{w.driven_by[name]}'")
        self.slots[name] = w.slot_index[name]
        if name in w.unconnected:
            w.unconnected.remove(name)
        return self.slots[name]
