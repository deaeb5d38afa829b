"""The runs as HTML a person reads offline: each run directory's `report.html` (its checks
with values, limits, margins and causes, its plots and files) and, for a batch, the
`index.html` of their table with verdicts and causes (cosim/templates)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import jinja2

from cosim.checks import MODEL_CHECKS, NOT_APPLICABLE

REPORT = "report.html"
INDEX = "index.html"


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("cosim", "templates"), autoescape=True,
                              undefined=jinja2.StrictUndefined)


def _write(path: Path, text: str) -> None:
    """Atomically: a reader never sees half a page."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _num(x: Any) -> str:
    return f"{x:.4g}" if isinstance(x, float) else ("-" if x is None else str(x))


def _check_rows(s: dict[str, Any]) -> list[dict[str, str]]:
    checks = s["checks"] or s.get("checks_to_violation", {})
    rows = []
    for name, c in checks.items():
        unit = c.get("unit", "")
        value, limit = c.get("value"), c.get("limit")
        margin = "-"
        if isinstance(value, float) and isinstance(limit, float) and limit:
            m = (value - limit) / abs(limit) if name == "climbs" else (limit - value) / abs(limit)
            margin = f"{100 * m:.0f} %"
        unexpected = not s["as_expected"].get(name, True)
        rows.append({"name": name + (" (model check)" if name in MODEL_CHECKS else ""),
                     "result": ("pass" if c["passed"] else "FAIL") + ("!" if unexpected else ""),
                     "css": "pass" if c["passed"] else "fail", "value": f"{_num(value)} {unit}",
                     "limit": f"{_num(limit)} {unit}", "margin": margin, "source": str(c.get("limit_source", "")),
                     "cause": str(c.get("cause", ""))})
    return rows


def _verdict(s: dict[str, Any]) -> str:
    return "as expected" if s.get("verdict") == "as expected" else "NOT as expected"


def write_run_page(s: dict[str, Any], run_dir: Path, index: str | None = None) -> Path:
    """run_dir/report.html for the run whose summary is `s`; `index`: the link back."""
    plots = sorted(p.name for p in run_dir.glob("*.png"))
    files = sorted(p.name for p in run_dir.iterdir() if p.is_file() and not p.name.startswith(".")
                   and p.suffix in (".json", ".csv", ".h5", ".log", ".blf", ".asc"))
    html = _environment().get_template("scenario.html.j2").render(
        s=s, verdict=_verdict(s), checks=_check_rows(s), plots=plots, files=files, index=index)
    path = run_dir / REPORT
    _write(path, html)
    return path


def write_index(summaries: list[dict[str, Any]], dirs: list[Path], where: Path) -> Path:
    """where/index.html: the batch's table, each row linking to its run's report.html."""
    from cosim.cli_run import COLUMNS

    columns: list[str] = []
    for s in summaries:
        columns += [n for n in s["checks"] if n not in columns]
    runs, causes = [], []
    for s, d in zip(summaries, dirs):
        write_run_page(s, d, os.path.relpath(where / INDEX, d))
        cells = {}
        for n, c in s["checks"].items():
            bang = "" if s["as_expected"].get(n, True) else "!"
            cells[n] = {"text": ("pass" if c["passed"] else "FAIL") + bang, "css": "pass" if c["passed"] else "fail"}
            if c.get("state") == NOT_APPLICABLE:
                cells[n] = {"text": "-", "css": "none"}
            if not c["passed"]:
                causes.append({"scenario": s["scenario"], "check": n, "expected": not bang,
                               "cause": c.get("cause") or f"{_num(c.get('value'))} against {_num(c.get('limit'))}"})
        invalid = s.get("invalid")
        runs.append({"name": s["scenario"], "link": os.path.relpath(d / REPORT, where), "distance": s["distance_m"],
                     "cells": cells, "verdict": _verdict(s),
                     "design": "-" if invalid else ("holds" if s["design"]["holds"] else "fails"),
                     "invalid": None if invalid is None else f"{invalid['invariant']}, {invalid['body']}: "
                                                             f"{s.get('remedy', '')}"})
    html = _environment().get_template("index.html.j2").render(
        runs=runs, columns=columns, short={c: COLUMNS.get(c, c) for c in columns}, causes=causes,
        n_expected=sum(s.get("verdict") == "as expected" for s in summaries))
    path = where / INDEX
    _write(path, html)
    return path
