"""Errors of the co-simulation master.

Every error the master raises is a CosimError. Those found before a run starts
(names, units, wiring) are ConfigurationErrors; those raised while stepping name the
component, the simulation time and the inputs of the failing step.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

from cosim.suggest import did_you_mean  # noqa: F401  (re-exported for the master's modules)


class CosimError(Exception):
    """Base class. `component`, `time_s`, `variable` and `inputs` are set when known;
    `status` is what status.json records for a run this error ended."""

    status = "failed"

    def __init__(self, message: str, *, component: str | None = None, time_s: float | None = None,
                 variable: str | None = None, inputs: Mapping[str, float] | None = None):
        super().__init__(message)
        self.message = message
        self.component = component
        self.time_s = time_s
        self.variable = variable
        self.inputs = dict(inputs) if inputs is not None else None
        self.results_dir: str | None = None  # set by Master.run once partial results are on disk
        self.results_until_s: float | None = None

    def __str__(self) -> str:
        if self.results_dir is None:
            return self.message
        until = "" if self.results_until_s is None else f" up to t = {self.results_until_s:.9g} s"
        return f"{self.message}\nResults{until} were kept in {self.results_dir}"


class ConfigurationError(CosimError, ValueError):
    """A problem found before the run starts: unknown names, units, wiring, settings."""

    def __init__(self, message: str | Iterable[str]):
        if not isinstance(message, str):
            problems = list(message)
            message = problems[0] if len(problems) == 1 else (
                f"{len(problems)} problems:\n" + "\n".join(f"  - {p}" for p in problems))
        super().__init__(message)


class ComponentError(CosimError):
    """A component failed (raised, or its FMU returned an error) during a step."""


class NonFiniteOutputError(ComponentError):
    """A component produced a NaN or infinite output."""


class InvariantViolation(CosimError):
    """A component found its physics broken (a body outside the pipe, a contact force
    beyond the model's range): the run is invalid, whatever its checks would say.

    `invariant` names the broken rule (e.g. 'left_pipe'), `body` what broke it, and
    value, limit and unit say by how much; `note` says where the limit comes from."""

    status = "invalid"

    def __init__(self, invariant: str, *, component: str, body: str, time_s: float, value: float,
                 limit: float, unit: str, note: str):
        super().__init__(f"INVALID run: {invariant}: {body} at t = {time_s:.9g} s "
                         f"({value:.6g} {unit} against the limit {limit:.6g} {unit}; {note})",
                         component=component, time_s=time_s)
        self.invariant, self.body = invariant, body
        self.value, self.limit, self.unit, self.note = value, limit, unit, note

    def as_dict(self) -> dict:
        return {"invariant": self.invariant, "component": self.component, "body": self.body,
                "time_s": self.time_s, "value": self.value, "limit": self.limit, "unit": self.unit,
                "note": self.note}


class DiskFullError(CosimError):
    """The results could not be written: no space left (or the file size limit). The
    rows written before are kept."""

    status = "disk_full"


class StepDiscarded(Exception):
    """An FMU's fmi2DoStep returned fmi2Discard without asking to end the simulation:
    under step control the step is rejected and retried shorter; otherwise the run fails."""


class FMUTerminated(Exception):
    """An FMU asked to end the simulation (fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true). Not an error: the master ends the run
    at `time_s`, the FMU's fmi2LastSuccessfulTime, with status 'terminated'."""

    def __init__(self, component: str, time_s: float | None):
        at = "" if time_s is None else f" at t = {time_s:.9g} s"
        super().__init__(f"component '{component}' asked to end the simulation{at} "
                         "(fmi2Discard with fmi2Terminated)")
        self.component, self.time_s = component, time_s
        self.index = -1                               # the component's index in the master
        self.step_ns: tuple[int, int] | None = None   # (t, h) of the step it ended, set by the master
