"""Runs of FMU components stepped in one C call (c/fmu_batch.c).

Per FMU and step the plain path makes three ctypes calls and a numpy gather from Python;
the batch makes one call for all consecutive FMUs of the Gauss-Seidel (or Jacobi) order,
with the same FMI calls in the same order, so the results are bit-identical. Compiled
with gcc on first use into cosim/master/build/ (cached by the source's hash); without a
C compiler the master keeps the plain path.
"""
from __future__ import annotations

import ctypes
from ctypes import POINTER, c_double, c_int, c_longlong, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np

from . import kernel
from .helper_so import compiled

SOURCE = Path(__file__).resolve().parent / "c" / "fmu_batch.c"


class _Member(ctypes.Structure):
    _fields_ = [("component", c_void_p), ("set_real", c_void_p), ("do_step", c_void_p), ("get_real", c_void_p),
                ("vr_in", POINTER(c_uint)), ("n_in", c_size_t), ("vr_out", POINTER(c_uint)), ("n_out", c_size_t),
                ("src", POINTER(c_longlong)), ("u", POINTER(c_double)), ("y", POINTER(c_double))]


_LIB = None


def library():
    """The compiled helper, or None where no C compiler is available."""
    global _LIB
    if _LIB is not None:
        return _LIB or None
    so = compiled(SOURCE)
    if so is None:
        _LIB = False
        return None
    lib = ctypes.CDLL(str(so))
    lib.fmu_batch_step.restype = c_int
    lib.fmu_batch_step.argtypes = [POINTER(_Member), c_int, POINTER(c_double), c_double, c_double,
                                   POINTER(c_int), POINTER(c_int)]
    _LIB = lib
    return lib


class BatchMemberError(Exception):
    """A member of a batch failed; `index` is its component index in the master."""

    def __init__(self, index: int, error: Exception):
        super().__init__(str(error))
        self.index, self.error = index, error


class FMUBatch:
    """Steps the given FMU components (in order) with one C call.

    members: (component index, FMUComponent, u view, y view, src index array or None).
    signals: the master's signal vector (y views are slices of it)."""

    _CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")

    def __init__(self, lib, members, signals: np.ndarray):
        self._lib = lib
        self._index = [m[0] for m in members]
        self._comps = [m[1] for m in members]
        self._keep = []  # arrays the C side points into
        arr = (_Member * len(members))()
        for slot, (_, comp, u, y, src) in zip(arr, members):
            for buf in (u, y):
                if not (buf.flags.c_contiguous and buf.dtype == np.float64):
                    raise ValueError("batch buffers must be contiguous float64")
            slot.component = comp._c.value
            slot.set_real = ctypes.cast(comp._set_real, c_void_p).value
            slot.do_step = ctypes.cast(comp._do_step, c_void_p).value
            slot.get_real = ctypes.cast(comp._get_real, c_void_p).value
            slot.vr_in = ctypes.cast(comp._vr_in, POINTER(c_uint))
            slot.n_in = comp._n_in
            slot.vr_out = ctypes.cast(comp._vr_out, POINTER(c_uint))
            slot.n_out = comp._n_out
            if src is not None:
                s = np.ascontiguousarray(src, dtype=np.int64)
                self._keep.append(s)
                slot.src = s.ctypes.data_as(POINTER(c_longlong))
            slot.u = u.ctypes.data_as(POINTER(c_double))
            slot.y = y.ctypes.data_as(POINTER(c_double))
        self._arr, self._n = arr, len(members)
        self._sig = signals.ctypes.data_as(POINTER(c_double))
        self._stage, self._status = c_int(0), c_int(0)
        self._stage_p, self._status_p = ctypes.byref(self._stage), ctypes.byref(self._status)
        self._keep += [signals]

    def step(self, t_ns: int, h_ns: int) -> None:
        k = self._lib.fmu_batch_step(self._arr, self._n, self._sig, t_ns / 1e9, h_ns / 1e9,
                                     self._stage_p, self._status_p)
        if k >= 0:
            raise self.error(k, self._stage.value, self._status.value)

    def error(self, k: int, stage: int, status: int) -> BatchMemberError:
        """The failure of member k in its call `stage` (0 set, 1 step, 2 get) with `status`."""
        comp = self._comps[k]
        try:
            comp._raise(self._CALLS[stage], status)
        except Exception as e:
            return BatchMemberError(self._index[k], e)
        return BatchMemberError(self._index[k], RuntimeError(f"{self._CALLS[stage]} returned {status}"))

    def kernel_stage(self) -> _KernelStage:
        return _KernelStage(self)


class _KernelStage(kernel.Stage):
    """The batch in the stepping kernel: one fmu_batch_step call per step."""

    kind = kernel.FMUS

    def __init__(self, batch: FMUBatch):
        self.batch = batch
        self.ctx = kernel.FmusContext(ctypes.cast(batch._lib.fmu_batch_step, c_void_p).value,
                                      ctypes.addressof(batch._arr), batch._n)

    def failure(self, k) -> Exception:
        return self.batch.error(k.failed_member, k.failed_call, k.failed_status)
