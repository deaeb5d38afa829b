"""Study files (cosim/tuning/studies/*.toml): which scenario parameters a sweep varies,
over which values, on which scenarios. Loading validates every entry before anything runs.

    [study]
    name = "small"                        # default: the file stem
    description = "one line"
    scenarios = ["vertical_acrylic"]      # names in cosim/scenarios, or .toml paths
    sampler = "grid"                      # grid (every combination) | random | lhs
    samples = 20                          # random, lhs: number of points
    seed = 0                              # random, lhs

    [overrides]                           # set in every run, before the swept parameters
    "scenario.duration_s" = 1.5           # (unquoted dotted keys mean the same)

    [[param]]
    path = "actuators.DriveMotor.w_vel"   # a scenario-override path (below)
    values = [60.0, 188.5, 500.0]         # grid: these values ...
    [[param]]
    path = "pipe.mu"
    min = 0.35                            # ... or min, max and count (random, lhs: min, max)
    max = 0.7
    count = 4
    scale = "linear"                      # or "log" (evenly spaced in log; min > 0)

Paths, in the scenario files' units (SI; angles only in keys ending _deg):
    <section>.<key>                   any key of [scenario] [robot] [springs] [gait] [checks] [can] [expect]
    springs.stiffness_Nm_per_deg[i]   one joint, i = 0 (J1) .. 3 (J4); the others keep the design's
    springs.preload_deg[i]
    pipe.<key>                        mu, diameter, direction_deg, start[i]: the pipe's defaults
    pipe.segment[i].<key>             a key of the i-th [[pipe.segment]] table (from 0)
    actuators.<Type>.<parameter>      a settable parameter of fmus/build/<Type>.fmu
A parameter value the scenario rejects (out of range) fails that point only; an unknown
path fails the whole study at load time, with a did-you-mean.

The keys of [study] and [[param]] are declared once, in StudyTable and ParamTable
(cosim.schema: kind, default, range, what it is), and checked against the declarations;
the rules between keys (values or a range, what each sampler needs) are checked here.
docs/tuning.md's key tables are generated from them (cosim.tuning.study_docs).
"""
from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from cosim import scenario as S
from cosim.schema import REQUIRED, choice, entries, number, strings, text, unknown_keys, whole
from cosim.schema import parse as parse_table
from cosim.suggest import did_you_mean

STUDY_DIR = Path(__file__).resolve().parent / "studies"
SAMPLERS = ("grid", "random", "lhs")
SCALES = ("linear", "log")
TOP_KEYS = ("study", "overrides", "param")
# Scenario lists that a single index may address, and their lengths.
LISTS = {("springs", "stiffness_Nm_per_deg"): 4, ("springs", "preload_deg"): 4, ("pipe", "start"): 2}


class StudyError(ValueError):
    """A study that cannot run; the message names the file, the entry and how to fix it."""


# A study's points are co-simulations of seconds each: more than this is a typo, not a plan
# (a billion of them would fill the memory before the first ran).
MAX_POINTS = 100_000

@dataclass(frozen=True, kw_only=True)
class StudyTable:
    """The study: its name, the scenarios every point runs on and how the points are drawn."""

    name: str | None = text(None, help="the study's name, that of its sweep directory; default: the file stem")
    description: str = text("", help="one line: what the study asks")
    scenarios: list[str] = strings(help="what every point runs on: names in cosim/scenarios, or .toml "
                                                     "paths, relative to the study file")
    sampler: str = choice("grid", SAMPLERS, help="grid: every combination of the parameters' values; random: "
                                                 "uniform draws, lhs: a Latin hypercube, both in the box min..max")
    samples: int | None = whole(None, 1, MAX_POINTS, help="random, lhs: the number of points; not for grid")
    seed: int = whole(0, 0, help="random, lhs: seed of the draws")


@dataclass(frozen=True, kw_only=True)
class ParamTable:
    """One swept parameter: a scenario path and its values, given or as a range."""

    path: str = text(REQUIRED, help='the scenario value it sets: a path such as "pipe.mu"')
    values: list[Any] | None = entries(None, help="grid: the values, in the scenario's units; or min, max, count")
    min: float | None = number(None, help="lower end of the range, in the scenario's units")
    max: float | None = number(None, help="upper end of the range")
    count: int | None = whole(None, 2, MAX_POINTS, help="grid: points from min to max, both ends included")
    scale: str = choice("linear", SCALES,
                        help="spacing of the range: linear, or log: evenly spaced in log, needs min > 0")
    label: str | None = text(None, help="axis label of the plots; default: the path")


# TOML table -> its declaration, in the order of the docs.
TABLES: dict[str, type] = {"study": StudyTable, "param": ParamTable}


@dataclass(frozen=True)
class Target:
    """Where a value goes in a scenario document: keys and list indices from the top."""
    path: str
    steps: tuple[str | int, ...]
    kind: str  # float, int, bool, str or list

    @property
    def numeric(self) -> bool:
        return self.kind in ("float", "int")


@dataclass(frozen=True)
class Param:
    target: Target
    values: tuple[Any, ...] | None  # explicit grid values, else lo/hi(/count)
    lo: float | None = None
    hi: float | None = None
    count: int | None = None
    scale: str = "linear"
    label: str = ""

    @property
    def path(self) -> str:
        return self.target.path

    def grid(self) -> list[Any]:
        if self.values is not None:
            return list(self.values)
        count = cast(int, self.count)       # a range without values has a count on a grid
        u = [k / (count - 1) for k in range(count)]
        return [self.from_unit(x) for x in u]

    def from_unit(self, u: float) -> Any:
        """The value at u in [0, 1] of the range (log scale: evenly spaced in log)."""
        lo, hi = cast(float, self.lo), cast(float, self.hi)     # set when values is None
        if self.scale == "log":
            x = math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        else:
            x = lo + u * (hi - lo)
        x = min(max(x, lo), hi)  # no rounding past the ends
        return int(round(x)) if self.target.kind == "int" else float(x)

    def spec(self) -> dict[str, Any]:
        d: dict[str, Any] = {"path": self.path, "scale": self.scale}
        if self.values is not None:
            d["values"] = list(self.values)
        else:
            d.update(min=self.lo, max=self.hi, count=self.count)
        return d


@dataclass(frozen=True)
class ScenarioRef:
    label: str       # the scenario's name (the file stem unless it sets [scenario] name)
    path: Path
    doc: dict[str, Any]  # the parsed TOML, which the runs copy and modify
    sha: str         # of the file's text: a changed scenario file changes the study


@dataclass
class Study:
    path: Path | None
    name: str
    description: str
    scenarios: list[ScenarioRef]
    overrides: list[tuple[Target, Any]]
    params: list[Param]
    sampler: str = "grid"
    samples: int | None = None
    seed: int = 0

    @property
    def where(self) -> str:
        return str(self.path) if self.path else "study"

    def points(self) -> list[dict[str, Any]]:
        """Every point: path -> value, in a fixed order (grid: the last parameter fastest)."""
        if not self.params:
            return [{}]
        if self.sampler == "grid":
            return [dict(zip((p.path for p in self.params), combo))
                    for combo in itertools.product(*(p.grid() for p in self.params))]
        import numpy as np
        d = len(self.params)
        samples = cast(int, self.samples)       # the random samplers require it
        if self.sampler == "lhs":
            from scipy.stats import qmc
            u = qmc.LatinHypercube(d=d, rng=self.seed).random(samples)
        else:
            u = np.random.default_rng(self.seed).random((samples, d))
        return [{p.path: p.from_unit(float(u[i, j])) for j, p in enumerate(self.params)}
                for i in range(samples)]

    def manifest(self) -> dict[str, Any]:
        """What determines the results: a sweep directory belongs to one manifest."""
        pts = self.points()
        body = {"scenarios": {s.label: s.sha for s in self.scenarios},
                "overrides": {t.path: v for t, v in self.overrides}, "points": pts}
        fp = hashlib.sha256(json.dumps(body, sort_keys=True, default=repr).encode()).hexdigest()[:16]
        return {"fingerprint": fp, "study_file": self.where, "name": self.name,
                "scenarios": body["scenarios"], "overrides": body["overrides"],
                "sampler": self.sampler, "samples": self.samples, "seed": self.seed,
                "params": [p.spec() for p in self.params], "points": len(pts)}


# -- paths ---------------------------------------------------------------------------

_TOKEN = re.compile(r"^([A-Za-z_]\w*)(?:\[(\d+)\])?$")


_KINDS = {"number": "float", "whole": "int", "flag": "bool", "text": "str", "choice": "str", "numbers": "list",
          "names": "list"}


@functools.cache
def actuator_parameters(typ: str) -> tuple[dict[str, str], dict[str, str]]:
    """(settable Real parameters, calculated parameters) of an actuator FMU: name -> description."""
    from cosim.master.fmu_file import load_model_description

    fmu = Path(S.__file__).resolve().parents[1] / "fmus" / "build" / f"{typ}.fmu"
    if not fmu.exists():
        raise ValueError(f"{fmu} is missing: build the actuator FMUs first (make fmus)")
    md = load_model_description(fmu, typ)
    settable = {v.name: v.description or "" for v in md.modelVariables
                if v.causality == "parameter" and v.type == "Real"}
    calculated = {v.name: v.description or "" for v in md.modelVariables if v.causality == "calculatedParameter"}
    return settable, calculated


def _known_paths() -> list[str]:
    from cosim.pipe.spec import PIPE_KEYS
    out = [f"{sec}.{key}" for sec, keys in S.SCHEMA.items() for key in keys]
    out += [f"pipe.{k}" for k in PIPE_KEYS if k != "segment"]
    return out + [f"actuators.{t}" for t in S.ACTUATOR_TYPES]


def _unknown(path: str, options: Sequence[str], what: str = "parameter", valid: str = "") -> ValueError:
    hint = did_you_mean(path, options, what, n=2, list_when_none=False)
    if not hint:
        hint = f" ({valid or 'valid: ' + ', '.join(sorted(options))})"
    return ValueError(f"unknown {what} '{path}'{hint}")


_SECTIONS = "valid: " + ", ".join(f"{s}.<key>" for s in S.SCHEMA) + ", pipe.<key>, pipe.segment[i].<key>, " \
    "actuators.<Type>.<parameter>"


def _index(path: str, section: str, key: str, idx: int | None) -> None:
    n = LISTS.get((section, key))
    if idx is None:
        return
    if n is None:
        raise ValueError(f"'{path}': {section}.{key} is not a list, drop the [{idx}]")
    if idx >= n:
        raise ValueError(f"'{path}': index {idx} is out of range, {section}.{key} has {n} entries ([0] .. [{n - 1}])")


def _actuator(path: str, rest: str) -> Target:
    typ, _, name = rest.partition(".")
    if typ not in S.ACTUATOR_TYPES:
        raise ValueError(f"unknown actuator '{typ}' in '{path}'"
                         + did_you_mean(typ, S.ACTUATOR_TYPES, "actuator type", n=1))
    settable, calculated = actuator_parameters(typ)
    if name in calculated:
        why = f" ({calculated[name]})" if calculated[name] else ""
        raise ValueError(f"'{path}': {typ}'s {name} is calculated from other parameters{why}; "
                         f"sweep the parameters it is calculated from instead (settable: "
                         + ", ".join(sorted(settable)) + ")")
    if name not in settable:
        raise ValueError(f"unknown {typ} parameter '{name}' in '{path}'"
                         + did_you_mean(name, settable, f"{typ} parameter", n=2))
    return Target(path, ("actuators", typ, name), "float")


def _pipe(path: str, parts: list[str], scenarios: Sequence[ScenarioRef]) -> Target:
    from cosim.pipe.spec import _DEFAULTED, PIPE_KEYS, SEGMENT_KEYS

    m = _TOKEN.match(parts[1]) if len(parts) > 1 else None
    if m is None:
        raise _unknown(path, [f"pipe.{k}" for k in PIPE_KEYS if k != "segment"] + ["pipe.segment[i].<key>"])
    key, idx = m.group(1), None if m.group(2) is None else int(m.group(2))
    if key == "segment":
        if idx is None or len(parts) != 3:
            raise ValueError(f"'{path}': address one key of one segment, e.g. 'pipe.segment[0].mu'")
        seg_key = parts[2]
        for ref in scenarios:
            segs = ref.doc.get("pipe", {}).get("segment", [])
            if idx >= len(segs):
                raise ValueError(f"'{path}': scenario {ref.label} has {len(segs)} pipe segment(s), "
                                 f"pipe.segment[0] .. pipe.segment[{len(segs) - 1}]")
            typ = segs[idx].get("type", "")
            allowed = SEGMENT_KEYS.get(typ, {})
            if seg_key not in allowed:
                raise ValueError(f"'{path}': pipe.segment[{idx}] of scenario {ref.label} is a {typ} segment, "
                                 f"which has no key '{seg_key}'" + did_you_mean(seg_key, allowed, "key", n=2))
        return Target(path, ("pipe", "segment", idx, seg_key), "float")
    if len(parts) != 2 or key not in PIPE_KEYS:
        raise _unknown(path, [f"pipe.{k}" for k in PIPE_KEYS if k != "segment"] + ["pipe.segment[i].<key>"])
    if key == "start":
        if idx is not None and idx >= 2:
            raise ValueError(f"'{path}': pipe.start is [x, y]: index 0 or 1")
        return Target(path, ("pipe", "start", idx) if idx is not None else ("pipe", "start"),
                      "float" if idx is not None else "list")
    if idx is not None:
        raise ValueError(f"'{path}': pipe.{key} is not a list, drop the [{idx}]")
    if key in _DEFAULTED:
        # The [pipe] key is only a default: where a segment sets its own, sweeping it does nothing.
        for ref in scenarios:
            for i, seg in enumerate(ref.doc.get("pipe", {}).get("segment", [])):
                if key in seg:
                    raise ValueError(f"'{path}' is the default of segments that do not set their own {key}, "
                                     f"but scenario {ref.label}'s pipe.segment[{i}] sets {key}: sweep "
                                     f"'pipe.segment[{i}].{key}' instead")
    return Target(path, ("pipe", key), "float")


def resolve(path: Any, scenarios: Sequence[ScenarioRef]) -> Target:
    """The target of a scenario-override path, checked against the scenario schema, the
    actuator FMUs and the given scenarios' pipes; ValueError says what is wrong."""
    if not isinstance(path, str) or not path.strip():
        raise ValueError(f"a path must be a string like 'pipe.mu', got {path!r}")
    parts = path.split(".")
    head = parts[0]
    if head == "actuators":
        return _actuator(path, path[len("actuators."):])
    if head == "pipe":
        return _pipe(path, parts, scenarios)
    if head not in S.SCHEMA or len(parts) != 2:
        raise _unknown(path, _known_paths(), valid=_SECTIONS)
    m = _TOKEN.match(parts[1])
    keys = S.SCHEMA[head]
    if m is None or m.group(1) not in keys:
        raise _unknown(path, [f"{head}.{k}" for k in keys])
    key, idx = m.group(1), None if m.group(2) is None else int(m.group(2))
    _index(path, head, key, idx)
    if idx is not None:
        return Target(path, (head, key, idx), "float")
    return Target(path, (head, key), _KINDS[keys[key].kind])


# -- applying values -----------------------------------------------------------------

def design_springs_deg(scn: S.Scenario) -> tuple[list[float], list[float]]:
    """(k1..k4 in N m/deg, q0 in deg) of the springs the scenario's run would use: taken
    from the assembly itself, so they stay the design whatever it becomes."""
    from cosim.assembly import build

    asm = build(scn)
    try:
        return ([k * math.pi / 180 for k in asm.springs.stiffness],
                [math.degrees(q) for q in asm.springs.preload])
    finally:
        for f in asm.fmus:
            f.close()


def _assign(doc: dict[str, Any], target: Target, value: Any, path: Path | None) -> None:
    *head, last = target.steps
    node: Any = doc
    for k, step in enumerate(head):
        if isinstance(step, int):
            node = node[step]
        elif k + 1 < len(head) or not isinstance(last, int):
            node = node.setdefault(step, {})
        else:  # the list one entry of which is set: the scenario's, else its default
            if node.get(step) is None:
                node[step] = _default_list(doc, cast(str, head[0]), step, path)    # a section name
            node[step] = list(node[step])
            node = node[step]
    node[last] = value


def _default_list(doc: dict[str, Any], section: str, key: str, path: Path | None) -> list[float]:
    if section == "pipe":
        return [0.0, 0.0]
    k_deg, q0_deg = design_springs_deg(S.parse(copy.deepcopy(doc), path))
    if key == "preload_deg" and doc.get("springs", {}).get("stiffness_Nm_per_deg") is None:
        # explicit preloads only count together with explicit stiffness (cosim.assembly)
        doc.setdefault("springs", {})["stiffness_Nm_per_deg"] = k_deg
    return k_deg if key == "stiffness_Nm_per_deg" else q0_deg


def scenario_with(ref: ScenarioRef, assignments: Sequence[tuple[Target, Any]]) -> S.Scenario:
    """The scenario with these values set (in order); ScenarioError if it rejects one."""
    doc = copy.deepcopy(ref.doc)
    for target, value in assignments:
        _assign(doc, target, value, ref.path)
    return S.parse(doc, ref.path)


# -- loading -------------------------------------------------------------------------

def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        p = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flatten(v, p))
        else:
            out[p] = v
    return out


def _scenario_ref(name: Any, study_path: Path | None) -> ScenarioRef:
    if not isinstance(name, str) or not name:
        raise S.ScenarioError(f"a scenario is a name or a .toml path, got {name!r}")
    p = Path(name)
    if p.suffix:
        here = [study_path.parent / p] if study_path is not None and not p.is_absolute() else []
        found = next((c for c in [*here, p] if c.exists()), None)
        if found is None:
            raise S.ScenarioError(f"scenario file '{name}' not found (looked in "
                                  + ", ".join(str(c.parent.resolve()) for c in [*here, p]) + ")")
        p = found
    scn = S.load(p if p.suffix else name)  # validates the scenario (did-you-mean for names)
    S.path_name(scn.name, f"scenario {name!r}: its name (a run directory's)")
    file = cast(Path, scn.path)            # load() records the file
    source = Path(file).read_text()
    return ScenarioRef(scn.name, Path(file), tomllib.loads(source), hashlib.sha256(source.encode()).hexdigest()[:16])


def _param(where: str, raw: Any, sampler: str, scenarios: Sequence[ScenarioRef]) -> Param:
    """One [[param]] table: its keys checked against ParamTable, its path resolved against
    the scenarios, then its values or its range."""
    t: ParamTable = parse_table(ParamTable, raw, lambda key: f"{where} {key}", StudyError)
    try:
        target = resolve(t.path, scenarios)
    except ValueError as exc:
        raise StudyError(f"{where}: {exc}") from None
    where = f"{where} ({target.path})"
    label = target.path if t.label is None else t.label
    if t.values is not None:
        return Param(target, _given_values(where, t, sampler), scale=t.scale, label=label)
    lo, hi = _range(where, t, sampler, target)
    return Param(target, None, lo, hi, t.count, t.scale, label)


def _given_values(where: str, t: ParamTable, sampler: str) -> tuple[Any, ...]:
    """values = [...]: on a grid only, instead of a range, each value once."""
    vals = cast(list, t.values)
    if any(v is not None for v in (t.min, t.max, t.count)):
        raise StudyError(f"{where}: give either values or min/max/count, not both")
    if sampler != "grid":
        raise StudyError(f"{where}: sampler '{sampler}' draws from a range: give min and max instead of values")
    seen = [json.dumps(v, sort_keys=True, default=repr) for v in vals]   # TOML dates are not JSON
    if len(set(seen)) != len(seen):
        raise StudyError(f"{where}: values repeat ({vals!r}): each point would run twice")
    return tuple(vals)


def _range(where: str, t: ParamTable, sampler: str, target: Target) -> tuple[float, float]:
    """min and max (and count, which a grid needs and the random samplers refuse) of a
    numeric target; a whole-number target has no more grid points than whole numbers."""
    grid = sampler == "grid"
    given = {"min": t.min, "max": t.max} | ({"count": t.count} if grid else {})
    missing = [k for k, v in given.items() if v is None]
    if missing:
        raise StudyError(f"{where}: give values = [...] or min, max" + (", count" if grid else "")
                         + f" (missing {', '.join(missing)})")
    if not target.numeric:
        raise StudyError(f"{where}: {target.path} is not a number ({target.kind}): list its values = [...]")
    lo, hi = cast(float, t.min), cast(float, t.max)     # not missing
    if not hi > lo:
        raise StudyError(f"{where}: empty range: min = {lo:g} must be below max = {hi:g} "
                         "(for a single value use values = [x])")
    if t.scale == "log" and lo <= 0:
        raise StudyError(f"{where}: scale = \"log\" needs min > 0, got {lo:g}")
    if not grid and t.count is not None:
        raise StudyError(f"{where}: count is for sampler = \"grid\"; '{sampler}' draws [study] samples points")
    if target.kind == "int" and t.count and t.count > int(math.floor(hi) - math.ceil(lo)) + 1:
        raise StudyError(f"{where}: {target.path} is a whole number: "
                         f"count = {t.count} repeats values in [{lo:g}, {hi:g}]")
    return lo, hi


def _study_table(where: str, data: dict[str, Any], path: Path | None) -> tuple[StudyTable, str]:
    """The [study] table, checked against StudyTable and its sampler's needs, and the
    study's name (a directory name)."""
    if "study" not in data:
        raise StudyError(f"{where}: the [study] table is required (with scenarios = [...])")
    t: StudyTable = parse_table(StudyTable, data["study"], lambda key: f"{where}: [study] {key}", StudyError)
    if t.sampler == "grid" and t.samples is not None:
        raise StudyError(f"{where}: [study] samples is for sampler = \"random\" or \"lhs\"; "
                         "a grid runs every combination")
    if t.sampler != "grid" and t.samples is None:
        raise StudyError(f"{where}: [study] sampler = \"{t.sampler}\" needs samples = a whole number >= 1 "
                         "(the number of points it draws)")
    name = t.name or (path.stem if path else "study")
    try:
        S.path_name(name, f"{where}: [study] name")
    except S.ScenarioError as exc:
        raise StudyError(str(exc)) from None
    return t, name


def _scenario_refs(where: str, names: list[str], path: Path | None) -> list[ScenarioRef]:
    """The scenarios of [study] scenarios, loaded (and so validated), each once."""
    refs = []
    for name in names:
        try:
            refs.append(_scenario_ref(name, path))
        except S.ScenarioError as exc:
            raise StudyError(f"{where}: [study] scenarios: {exc}") from None
    labels = [r.label for r in refs]
    if len(set(labels)) != len(labels):
        raise StudyError(f"{where}: [study] scenarios: a scenario is listed twice ({', '.join(labels)})")
    return refs


def _overrides(where: str, raw: Any, refs: Sequence[ScenarioRef]) -> list[tuple[Target, Any]]:
    """[overrides]: path = value (dotted keys flattened), each path resolved."""
    if not isinstance(raw, dict):
        raise StudyError(f"{where}: [overrides] must be a table of path = value")
    out = []
    for p, v in _flatten(raw).items():
        try:
            out.append((resolve(p, refs), v))
        except ValueError as exc:
            raise StudyError(f"{where}: [overrides] {exc}") from None
    return out


def _params(where: str, raw: Any, sampler: str, refs: Sequence[ScenarioRef],
            overrides: Sequence[tuple[Target, Any]]) -> list[Param]:
    """The [[param]] tables (a single [param] table counts as a list of one), each path
    swept once and not overridden too."""
    tables = raw if isinstance(raw, list) else [raw]   # `param = 5` is one table that is not one
    params = [_param(f"{where}: [[param]] #{i + 1}", t, sampler, refs) for i, t in enumerate(tables)]
    paths = [p.path for p in params]
    dup = [p for p in paths if paths.count(p) > 1]
    if dup:
        raise StudyError(f"{where}: [[param]] {dup[0]} is swept twice: merge its values into one table")
    clash = [p for p in paths if p in {t.path for t, _ in overrides}]
    if clash:
        raise StudyError(f"{where}: {clash[0]} is both in [overrides] and swept: drop one")
    if sampler != "grid" and not params:
        raise StudyError(f"{where}: sampler = \"{sampler}\" needs at least one [[param]] to draw")
    return params


def _check_overrides(where: str, refs: Sequence[ScenarioRef], overrides: Sequence[tuple[Target, Any]]) -> None:
    """A bad override would fail every point: refuse it now, on every scenario."""
    from cosim.pipe import network_from_dict

    for ref in refs:
        try:
            scn = scenario_with(ref, overrides)
            network_from_dict(scn.pipe, source=scn.pipe_source)
        except ValueError as exc:
            raise StudyError(f"{where}: [overrides] on scenario {ref.label}: {exc}") from None


def _check_values(where: str, refs: Sequence[ScenarioRef], overrides: Sequence[tuple[Target, Any]],
                  params: Sequence[Param]) -> None:
    """Every swept value (a grid's values, a range's ends) on every scenario, with the
    overrides: a value the scenario refuses would fail its points at run time."""
    from cosim.pipe import network_from_dict

    for p in params:
        for value in (p.values if p.values is not None else (p.from_unit(0.0), p.from_unit(1.0))):
            for ref in refs:
                try:
                    scn = scenario_with(ref, [*overrides, (p.target, value)])
                    network_from_dict(scn.pipe, source=scn.pipe_source)
                except ValueError as exc:
                    raise StudyError(f"{where}: [[param]] {p.path} = {value!r} on scenario {ref.label}: "
                                     f"{exc}") from None


def parse(data: dict[str, Any], path: Path | None = None) -> Study:
    """Validate a parsed study file: tables and keys (against their declarations),
    scenarios, override and parameter paths, ranges, and the overrides' values on every
    scenario."""
    where = str(path) if path else "study"
    unknown_keys(data, TOP_KEYS, lambda key: f"{where}: [{key}]", StudyError, what="table")
    st, name = _study_table(where, data, path)
    refs = _scenario_refs(where, st.scenarios, path)
    overrides = _overrides(where, data.get("overrides", {}), refs)
    params = _params(where, data.get("param", []), st.sampler, refs, overrides)
    _check_overrides(where, refs, overrides)
    _check_values(where, refs, overrides, params)
    if st.sampler == "grid":
        n = len(refs) * math.prod(len(p.values) if p.values is not None else cast(int, p.count) for p in params)
        if n > MAX_POINTS:
            raise StudyError(f"{where}: the grid has {n:,} points ({len(refs)} scenarios x the parameters' values); "
                             f"allowed: at most {MAX_POINTS:,}")
    return Study(path, name, st.description, refs, overrides, params, st.sampler, st.samples, st.seed)


def load(name_or_path: str | Path) -> Study:
    """A study by path, or by name (cosim/tuning/studies/NAME.toml)."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        p = STUDY_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        known = sorted(f.stem for f in STUDY_DIR.glob("*.toml"))
        raise StudyError(f"study file '{name_or_path}' not found"
                         + did_you_mean(str(name_or_path), known, "shipped study", n=1))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise StudyError(f"{p}: not a text file (byte {exc.start} is not UTF-8): a study is a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise StudyError(f"{p}: not valid TOML here: its arrays or tables are nested too deeply") from None
    return parse(data, p)
