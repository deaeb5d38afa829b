"""An FMU file before it is loaded: a zip archive with an FMI 2.0 Co-Simulation
modelDescription and a binary for this platform, no entry pointing outside it; the
modelDescription read once per file; the ranges its parameters allow.
"""
from __future__ import annotations

import functools
import math
import re
from pathlib import Path

from fmpy import read_model_description

from .errors import ConfigurationError

__all__ = ["load_model_description", "parameter_range", "range_text", "out_of_range", "platform_name", "unit_of"]


def platform_name() -> str:
    from fmpy import platform
    return platform


@functools.lru_cache(maxsize=64)
def _read_model_description(path: str, _mtime_ns: int, _size: int):
    """FMPy's reading of a modelDescription, once per file as it stands (a run parses
    each of its FMUs once, not once per instance); treat it as read-only."""
    return read_model_description(path)


def load_model_description(path: Path, who: str = "FMU"):
    """The modelDescription of an FMI 2.0 Co-Simulation FMU with a binary for this
    platform; anything else is a ConfigurationError that says what the file is."""
    import zipfile

    where = f"{who}: {path}"
    if not path.is_file():
        raise ConfigurationError(f"{where} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            head = z.read("modelDescription.xml")[:400] if "modelDescription.xml" in names else None
    except (zipfile.BadZipFile, OSError) as exc:
        raise ConfigurationError(f"{where} is not an FMU: not a readable zip archive ({exc}; an empty or cut-off "
                                 "file?)") from None
    if head is None:
        raise ConfigurationError(f"{where} is not an FMU: it has no modelDescription.xml")
    outside = next((n for n in names if n.startswith(("/", "\\")) or ".." in re.split(r"[/\\]", n)), None)
    if outside is not None:
        raise ConfigurationError(f"{where} is not a valid FMU: its entry {outside!r} points outside the FMU "
                                 "(refused before anything is extracted)")
    version = re.search(rb'fmiVersion\s*=\s*"([^"]*)"', head)
    if version and not version.group(1).startswith(b"2."):
        raise ConfigurationError(f"{where} is an FMI {version.group(1).decode()} FMU; this master runs "
                                 "FMI 2.0 Co-Simulation FMUs")
    try:
        st = path.stat()
        md = _read_model_description(str(path), st.st_mtime_ns, st.st_size)
    except Exception as exc:  # lxml's XMLSyntaxError, FMPy's schema validation
        raise ConfigurationError(f"{where}: its modelDescription.xml is not valid: {str(exc).strip()}") from None
    if md.coSimulation is None:
        raise ConfigurationError(f"{where} has no CoSimulation element (a Model Exchange-only FMU); this master "
                                 "runs FMI 2.0 Co-Simulation FMUs")
    ext = {"linux64": ".so", "win64": ".dll", "darwin64": ".dylib"}.get(platform_name(), ".so")
    binary = f"binaries/{platform_name()}/{md.coSimulation.modelIdentifier}{ext}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise ConfigurationError(f"{where} has no binary for this platform ({binary}); it has "
                                 + (f"binaries for {', '.join(have)}" if have else "no binaries"))
    return md


def unit_of(v) -> str:
    """A model variable's unit, its own or its declared type's ('' if none)."""
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return ""


def parameter_range(v) -> tuple[float, float]:
    """(min, max) of a model variable from its modelDescription, -/+inf where not given."""
    lo = float(v.min) if getattr(v, "min", None) is not None else -math.inf
    hi = float(v.max) if getattr(v, "max", None) is not None else math.inf
    return lo, hi


def range_text(lo: float, hi: float, unit: str = "") -> str:
    """'(0, inf) N.m' for min = 1e-60 (the Modelica way of writing > 0), else '[lo, hi]'."""
    left = "(0" if 0.0 < lo <= 1e-30 else ("(-inf" if lo == -math.inf else f"[{lo:g}")
    right = "inf)" if hi == math.inf else f"{hi:g}]"
    return f"{left}, {right}" + (f" {unit}" if unit and unit != "1" else "")


def out_of_range(v, value: float) -> str | None:
    """Why a Real value is outside the variable's min/max, or None if it is inside."""
    lo, hi = parameter_range(v)
    if lo <= value <= hi:
        return None
    return (f"{value:g} is outside the allowed range {range_text(lo, hi, unit_of(v))} "
            "(the FMU's modelDescription min/max)")
