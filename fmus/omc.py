"""Optional second compiler: OpenModelica's omc, where it is on PATH.

The same .mo files are loaded and each class is exported with buildModelFMU as an FMI 2.0
FMU with both Model Exchange and Co-Simulation (CVODE inside doStep). Nothing here is
needed for the default pymoca pipeline.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .build import BuildResult, identifier_of
from .errors import ToolchainError


def available() -> bool:
    return shutil.which("omc") is not None


def build(class_names: Sequence[str], sources: Sequence[Path | str], out_dir: Path) -> list[BuildResult]:
    if not available():
        raise ToolchainError("omc (OpenModelica) is not on PATH: install OpenModelica, or build with the "
                             "default compiler (make fmus, without COMPILER=omc)")
    roots = []
    for s in map(Path, sources):
        pkg = s / "package.mo" if s.is_dir() else s
        roots.append(pkg.resolve())
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for name in class_names:
        ident = identifier_of(name)
        with tempfile.TemporaryDirectory(prefix=f"omc-{ident}-") as tmp:
            script = "".join(f'loadFile("{r}"); getErrorString();\n' for r in roots)
            script += ('setCommandLineOptions("--fmiFlags=s:cvode"); getErrorString();\n'
                       f'buildModelFMU({name}, version="2.0", fmuType="me_cs", fileNamePrefix="{ident}"); '
                       "getErrorString();\n")
            mos = Path(tmp) / "build.mos"
            mos.write_text(script)
            proc = subprocess.run(["omc", str(mos)], cwd=tmp, capture_output=True, text=True)
            built = Path(tmp) / f"{ident}.fmu"
            if proc.returncode != 0 or not built.exists():
                raise ToolchainError(f"omc could not build {name}:\n{proc.stdout[-3000:]}{proc.stderr[-2000:]}")
            target = out_dir / f"{ident}.fmu"
            part = target.with_name(target.name + ".part")
            shutil.copy(built, part)
            os.replace(part, target)
            results.append(BuildResult(name, target, False, ""))
    return results
