"""The packages depend one way: fmus (the compiler) on neither of the others; can_bus on
cosim's core only (the component protocol in cosim.master, did-you-mean, the command-line
shell, the number predicates, the typed-table declarations), never on its orchestration
(assemblies, runs, scenarios, checks, design, tuning).
Every import counts, those inside functions too."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ("cosim.master", "cosim.suggest", "cosim.command", "cosim.numbers", "cosim.schema")


def imports(package: str, root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(file, line, imported module) of every import statement below the package."""
    out = []
    for path in sorted((root / package).rglob("*.py")):
        where = str(path.relative_to(root))
        if "build" in path.relative_to(root).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                out += [(where, node.lineno, a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.append((where, node.lineno, node.module))
    return out


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_can_bus_imports_only_cosims_core() -> None:
    bad = [f"{f}:{line} imports {m}" for f, line, m in imports("can_bus")
           if _within(m, ("cosim",)) and not _within(m, CORE)]
    assert not bad, "can_bus must not import cosim's orchestration:\n" + "\n".join(bad)


@pytest.mark.parametrize("other", ["cosim", "can_bus"])
def test_the_fmu_compiler_imports_neither_of_the_other_packages(other: str) -> None:
    bad = [f"{f}:{line} imports {m}" for f, line, m in imports("fmus") if _within(m, (other,))]
    assert not bad, "\n".join(bad)


def test_the_check_sees_lazy_imports(tmp_path: Path) -> None:
    # the scan must find an import inside a function, or the contract means nothing
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("import os\n\ndef f():\n    from cosim.assembly import build\n")
    assert imports("pkg", tmp_path) == [("pkg/m.py", 1, "os"), ("pkg/m.py", 4, "cosim.assembly")]
    assert not _within("cosim.assembly", CORE) and _within("cosim.master.fmu", CORE)
