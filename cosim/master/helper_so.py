"""Small C helpers compiled on first use with gcc (or $CC) into cosim/master/build/, one
shared library per source and flags (named by their SHA-256), so that a changed source is
built anew and concurrent processes never load half a file."""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

BUILD = Path(__file__).resolve().parent / "build"


def compiled(source: Path, flags: Sequence[str] = ("-O2",)) -> Path | None:
    """The shared library of a C source, built if needed; None without a C compiler."""
    code = source.read_bytes()
    digest = hashlib.sha256(code + " ".join(flags).encode()).hexdigest()[:12]
    so = BUILD / f"{source.stem}-{digest}.so"
    if so.exists():
        return so
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        return None
    BUILD.mkdir(parents=True, exist_ok=True)
    part = so.with_name(so.name + f".{os.getpid()}.part")
    subprocess.run([cc, *flags, "-shared", "-fPIC", str(source), "-o", str(part)], check=True, capture_output=True)
    os.replace(part, so)
    return so


def loaded(source: Path, flags: Sequence[str], layouts: Mapping[str, type], *, dll: Any = ctypes.CDLL) -> Any:
    """The library of a C source (compiled() of it) loaded with `dll`, after checking that each
    of its size functions (name: the ctypes Structure it must match) gives that structure's
    size; None without a C compiler."""
    so = compiled(source, flags)
    if so is None:
        return None
    lib = dll(str(so))
    for fn, cls in layouts.items():
        getattr(lib, fn).restype = ctypes.c_int64
        if getattr(lib, fn)() != ctypes.sizeof(cls):
            raise RuntimeError(f"{source} and its Python side disagree on the layout of {cls.__name__}")
    return lib
