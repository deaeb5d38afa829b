"""The wall query compiled (c/walls.c): the reference query of walls.py point by point in
C, the same bits. Built with gcc on first use like the master's helpers; without a C
compiler the network answers with the reference."""
from __future__ import annotations

import ctypes
from ctypes import c_int64, c_void_p
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.master.helper_so import compiled

from .walls import WallQuery, WallSide

if TYPE_CHECKING:
    from .walls import WallTables

SOURCE = Path(__file__).resolve().parent / "c" / "walls.c"
FLAGS = ("-O2", "-ffp-contract=off")   # no fused multiply-add: the reference's roundings

class Tables(ctypes.Structure):
    """The tables of one network as c/walls.c reads them (tables_t)."""
    _fields_ = [("solve", c_void_p), ("finish", c_void_p), ("window", c_void_p), ("interior", c_void_p),
                ("dmax", c_void_p), ("joints", c_void_p), ("all", c_void_p), ("m", c_int64)]


# per point: 31 doubles, 3 segment indices (int64), the fallback flag (1 byte)
BYTES_PER_POINT = 31 * 8 + 3 * 8 + 1

_LIB: Any = None


def library() -> Any:
    global _LIB
    if _LIB is None:
        so = compiled(SOURCE, FLAGS)
        if so is None:
            _LIB = False
        else:
            _LIB = ctypes.CDLL(str(so))
            _LIB.walls_query.restype = None
            _LIB.walls_query.argtypes = [ctypes.POINTER(Tables), c_int64, c_void_p, c_void_p, c_void_p]
    return _LIB or None


def compiled_walls(tables: WallTables) -> CompiledWalls | None:
    lib = library()
    return None if lib is None else CompiledWalls(lib, tables)


class CompiledWalls:
    """WallTables.query in one C call."""

    def __init__(self, lib: Any, t: WallTables):
        self.fn, self.m = lib.walls_query, t.m
        # the arrays the C side reads, kept alive here
        self._keep = [t.solve_table, t.finish_table, np.ascontiguousarray(t.window, dtype=np.int64),
                      np.ascontiguousarray(t.interior, dtype=np.uint8), np.ascontiguousarray(t.dmax, dtype=np.float64),
                      np.ascontiguousarray(t.joints, dtype=np.float64), np.arange(t.m, dtype=np.int64)]
        self._struct = Tables(*[a.ctypes.data for a in self._keep], t.m)
        self._tables = ctypes.byref(self._struct)

    def addresses(self) -> tuple[int, int]:
        """The query function's and the tables' addresses (for the stepping kernel, which
        calls it itself)."""
        return ctypes.cast(self.fn, c_void_p).value or 0, ctypes.addressof(self._struct)

    def query(self, p: np.ndarray, guess: np.ndarray | None) -> WallQuery:
        n = p.shape[0]
        block = np.empty(n * BYTES_PER_POINT, dtype=np.uint8)
        self.fn(self._tables, n, p.ctypes.data, None if guess is None else guess.ctypes.data, block.ctypes.data)
        return self.result(block, n)

    @staticmethod
    def result(block: np.ndarray, n: int) -> WallQuery:
        """The query of n points whose answer the C side laid out in `block` (views of it)."""
        out = block[:31 * 8 * n].view(np.float64)
        j = block[31 * 8 * n:34 * 8 * n].view(np.int64).reshape(3, n)
        fallback = block[34 * 8 * n:].view(bool)
        rows = out[:16 * n].reshape(2, n, 8)
        centre = out[16 * n:22 * n].reshape(3, n, 2)        # point, tangent, normal
        clear, s = out[27 * n:29 * n].reshape(2, n), out[29 * n:31 * n].reshape(2, n)
        left, right = (WallSide(clear[c], r[:, 2:4], r[:, 4:6], r[:, 0:2], s[c], j[c + 1], r[:, 7], r[:, 6])
                       for c, r in enumerate(rows))
        return WallQuery(out[22 * n:23 * n], j[0], out[23 * n:24 * n], out[24 * n:25 * n], centre[0], centre[1],
                         centre[2], out[25 * n:26 * n], out[26 * n:27 * n], left, right, fallback, (rows[0], rows[1]))
