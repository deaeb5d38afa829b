"""Quasi-static answers kept on disk by the hash of their inputs and of the design code.

A co-simulation asks the quasi-static model the same questions on every run of a
scenario (the friction its springs need where it starts); the answers take a few
hundred LPs and the import of scipy, most of a short run's start-up; the spring design
itself is one more LP. `disk_cached` keeps each answer in a small pickle named by the
SHA-256 of the function's name, the repr of its arguments (dataclasses and tuples of
floats repr exactly), the source of every module of cosim.design and the numpy and scipy
versions, so a changed input, a changed model (its classes included) or another solver
is computed anew. Only this package writes the files, in the user's own cache directory.

Where: $COCRIP_CACHE_DIR, else $XDG_CACHE_HOME/cocrip-cosim, else ~/.cache/cocrip-cosim.
A cache that cannot be read or written is not an error: the answer is computed.
"""
from __future__ import annotations

import functools
import hashlib
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])
_DESIGN_DIR = Path(__file__).resolve().parent
_LIBRARIES = ("numpy", "scipy", "casadi")


def cache_dir() -> Path:
    explicit = os.environ.get("COCRIP_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "cocrip-cosim"


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 over the design package's sources (file names and contents) and the
    versions of the libraries its answers come from (an LP solver's answer may move)."""
    from importlib.metadata import version

    h = hashlib.sha256(" ".join(f"{p}={version(p)}" for p in _LIBRARIES).encode())
    for path in sorted(_DESIGN_DIR.rglob("*.py")):
        h.update(str(path.relative_to(_DESIGN_DIR)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def key(name: str, args: tuple, kwargs: dict) -> str:
    text = repr((name, args, sorted(kwargs.items()), code_hash()))
    return hashlib.sha256(text.encode()).hexdigest()


def disk_cached(fn: F) -> F:
    """fn's answers cached on disk (see the module's docstring); exceptions are not cached."""
    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        path = cache_dir() / "design" / f"{key(name, args, kwargs)}.pkl"
        try:
            with path.open("rb") as f:
                return pickle.load(f)
        except Exception:   # absent, cut short or from another version: compute it
            pass
        value = fn(*args, **kwargs)
        _store(path, value)
        return value

    return wrapper  # type: ignore[return-value]


def _store(path: Path, value: Any) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(tmp, path)          # whole or absent, also with runs in parallel
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
