"""C code generation, compilation and ctypes calling of the robot's block Function.

The block Function (dynamics.block_function) is written to C by casadi.CodeGenerator and
compiled with `gcc -O2 -shared -fPIC` into cosim/robot/build/<key>/robot_<key>.so. The key
hashes what the generated code depends on: the source of the modules that build it, the
casadi version, the compiler flags and the structural layout (module kinds, contacts,
substeps). Numeric parameters are inputs of the Function, so changing them never
recompiles. A cache hit loads the library without building the symbolic model at all.

CasadiBlock evaluates the same Function through casadi's virtual machine (no C): the
slow reference the compiled code is checked against.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .bodies import Layout, param_layout
from .errors import CompileError

BUILD_DIR = Path(__file__).resolve().parent / "build"
# -march=native: about 30 % faster here; the library is a local cache, never shipped.
CFLAGS = ("-O2", "-march=native", "-shared", "-fPIC", "-std=c99")
_SOURCES = ("bodies.py", "contact.py", "dynamics.py", "compiled.py")
_FUNC = "robot_block"


def source_hash() -> str:
    """Hash of what the generated code depends on besides the layout: the modules that
    build it, casadi's version and the compiler flags (the robot model's identity)."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    h.update(ca.__version__.encode())
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()


def cache_key(layout: Layout) -> str:
    h = hashlib.sha256(source_hash().encode())
    h.update(json.dumps(layout.key, sort_keys=True).encode())
    return h.hexdigest()[:16]


def library_path(layout: Layout, build_dir: Path | None = None) -> Path:
    key = cache_key(layout)
    return (build_dir or BUILD_DIR) / key / f"robot_{key}.so"


def build_library(layout: Layout, build_dir: Path | None = None, *, force: bool = False) -> Path:
    """Generate and compile the block Function unless the cached library exists."""
    from .dynamics import block_function

    lib = library_path(layout, build_dir)
    if lib.exists() and not force:
        return lib
    lib.parent.mkdir(parents=True, exist_ok=True)
    fn = block_function(layout, _FUNC)
    # Write into a private temporary directory, then rename: concurrent builds of the
    # same key (parallel test workers) never see a half-written library.
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        cname = f"robot_{lib.parent.name}.c"
        cg = ca.CodeGenerator(cname, {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        src = Path(tmp) / cname
        out = Path(tmp) / lib.name
        cmd = ["gcc", *CFLAGS, "-o", str(out), str(src), "-lm"]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except FileNotFoundError as exc:
            raise CompileError("gcc not found on PATH: the compiled robot model needs a C "
                               "compiler (or use backend='casadi')") from exc
        if res.returncode != 0:
            raise CompileError(f"gcc failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
        os.replace(src, lib.with_suffix(".c"))
        os.replace(out, lib)
        (Path(tmp) / "layout.json").write_text(json.dumps(layout.key, indent=1))
        os.replace(Path(tmp) / "layout.json", lib.parent / "layout.json")
    return lib


class _Buffers:
    """Preallocated input/output arrays shared by both backends."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.x = np.zeros(layout.nx)
        self.x_next = np.zeros(layout.nx)
        self.u = np.zeros(layout.nu)
        self.walls = np.zeros(layout.nw)
        self.p = np.zeros(param_layout(layout).size)
        self.h = np.zeros(1)
        self.y = np.zeros(layout.ny)
        self.centres = np.zeros(2 * layout.nc)


class CompiledBlock(_Buffers):
    """The block Function as compiled C, called through ctypes on preallocated arrays.

    call(h) advances self.x by h (in place) and fills self.y and self.centres.
    """

    backend = "c"

    def __init__(self, layout: Layout, build_dir: Path | None = None):
        super().__init__(layout)
        self.path = build_library(layout, build_dir)
        try:
            self._lib = ctypes.CDLL(str(self.path))
        except OSError as exc:
            raise CompileError(f"cannot load {self.path}: {exc}") from exc
        fn = getattr(self._lib, _FUNC)
        work = getattr(self._lib, _FUNC + "_work")
        cint = ctypes.c_longlong
        sz = [cint() for _ in range(4)]
        work.argtypes = [ctypes.POINTER(cint)] * 4
        if work(*[ctypes.byref(v) for v in sz]) != 0:
            raise CompileError(f"{_FUNC}_work failed")
        n_arg, n_res, n_iw, n_w = (max(1, v.value) for v in sz)
        self._iw = (cint * n_iw)()
        self._w = np.zeros(n_w)
        dp = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [ctypes.POINTER(dp), ctypes.POINTER(dp), ctypes.POINTER(cint), dp,
                       ctypes.c_int]
        fn.restype = ctypes.c_int
        self._fn = fn

        def ptr(a: np.ndarray) -> Any:   # a ctypes pointer to the array's doubles
            return a.ctypes.data_as(dp)

        # Two argument sets with x and x_next swapped: a step toggles between them
        # instead of copying the state.
        self._sets = []
        for xa, xb in ((self.x, self.x_next), (self.x_next, self.x)):
            arg = (dp * n_arg)(ptr(xa), ptr(self.u), ptr(self.walls), ptr(self.p),
                               ptr(self.h))
            res = (dp * n_res)(ptr(xb), ptr(self.y), ptr(self.centres))
            self._sets.append((arg, res, xa, xb))
        self._cur = 0
        self._wp = ptr(self._w)

    @property
    def state(self) -> np.ndarray:
        """The current state array (a view; the block swaps buffers on every call)."""
        return self._sets[self._cur][2]

    def call(self, h: float) -> None:
        self.h[0] = h
        arg, res, _, _ = self._sets[self._cur]
        if self._fn(arg, res, self._iw, self._wp, 0) != 0:
            raise CompileError(f"{_FUNC} returned an error")
        self._cur ^= 1

    def kernel_fields(self, ctx: Any) -> None:
        """The block's function, argument sets and buffers in a kernel's robot context
        (cosim.master.kernel.RobotContext)."""
        ctx.fn, ctx.iw, ctx.w = ctypes.cast(self._fn, ctypes.c_void_p).value, ctypes.addressof(self._iw), \
            self._w.ctypes.data
        for i, (arg, res, _, _) in enumerate(self._sets):
            ctx.arg[i], ctx.res[i] = ctypes.addressof(arg), ctypes.addressof(res)
        ctx.u_blk, ctx.h_blk, ctx.y_blk = self.u.ctypes.data, self.h.ctypes.data, self.y.ctypes.data

    def evaluate(self, h: float) -> None:
        """Outputs at the current state without advancing it (h = 0 semantics for h)."""
        self.h[0] = h
        arg, res, _, _ = self._sets[self._cur]
        if self._fn(arg, res, self._iw, self._wp, 0) != 0:
            raise CompileError(f"{_FUNC} returned an error")


class CasadiBlock(_Buffers):
    """Reference backend: the same block Function evaluated by casadi (no C)."""

    backend = "casadi"

    def __init__(self, layout: Layout):
        super().__init__(layout)
        from .dynamics import block_function

        self._fn = block_function(layout, _FUNC)
        self._cur = 0
        self._bufs = (self.x, self.x_next)

    @property
    def state(self) -> np.ndarray:
        return self._bufs[self._cur]

    def _eval(self, h: float) -> np.ndarray:
        x_next, y, centres = self._fn(self.state, self.u, self.walls, self.p, h)
        self.y[:] = np.asarray(y).ravel()
        self.centres[:] = np.asarray(centres).ravel()
        return np.asarray(x_next).ravel()

    def call(self, h: float) -> None:
        x_next = self._eval(h)
        self._cur ^= 1
        self.state[:] = x_next

    def evaluate(self, h: float) -> None:
        self._eval(h)
