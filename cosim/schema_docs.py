"""Markdown of the typed-table declarations (cosim.schema) for the generated docs, and the
command line every generator shares: write the page, or only compare it (--check).
"""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosim.schema import Spec


def _num(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"
    return f'"{x}"' if isinstance(x, str) else str(x)


def cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _default(spec: Spec) -> str:
    if spec.required:
        return "required"
    return "-" if spec.default is None else f"`{_num(spec.default)}`"


def spec_table(declared: dict[str, Spec]) -> list[str]:
    """The markdown table of declared keys: type, unit, default, allowed values, help."""
    out = ["| key | type | unit | default | allowed | what it is |", "| --- | --- | --- | --- | --- | --- |"]
    for name, k in declared.items():
        out.append(f"| `{name}` | {k.type_name()} | {k.unit or '-'} | {_default(k)} | {k.allowed()} "
                   f"| {cell(k.help)} |")
    return out


def write_or_check(prog: str, doc: str | None, page: Path, render: Callable[[str], str],
                   argv: list[str] | None = None) -> int:
    """The generator's command line: page := render(its current text), or with --check
    exit 1 (saying how to fix it) when the page is not what render gives."""
    ap = argparse.ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help=f"only compare {page.name} with the declarations")
    ns = ap.parse_args(argv)
    old = page.read_text() if page.exists() else ""
    text = render(old)
    if ns.check:
        if text != old:
            print(f"{page} is not what the declarations give: run {prog}", file=sys.stderr)
            return 1
        return 0
    page.write_text(text)
    print(f"written: {page}")
    return 0
