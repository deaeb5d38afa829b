"""The stepping kernel (c/kernel.c): the master's fixed-step loop in C, for a plan whose
every entry steps in C (a batch of FMUs, the robot block, the compiled bus).

An entry takes part by offering `kernel_stage()`: a Stage, whose C context the kernel
steps and whose Python side does what only Python can when the kernel returns for it (the
robot's walls and invariants, the bus's host function and its log). The master keeps its
Python loop for everything else and for a step the kernel does not take (the first, a
shorter last one); both give the same bits (tests/test_kernel.py).
"""
from __future__ import annotations

import ctypes
from ctypes import POINTER, c_double, c_int, c_int64, c_void_p
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .helper_so import loaded
from .signals import raise_if_stopped

if TYPE_CHECKING:
    from .master import Master
    from .results import ResultWriter

SOURCE = Path(__file__).resolve().parent / "c" / "kernel.c"
FLAGS = ("-O2", "-ffp-contract=off")    # the Python loop's roundings

FMUS, ROBOT, BUS = 1, 2, 3              # stage kinds (kernel.c's STAGE_*)
(DONE, HOST, ROWS, WALLS, INVARIANTS, NONFINITE, BUS_HOST, BUS_FULL, FAILED) = range(9)
STEPS_PER_CALL = 256                    # at most, so that signals and flushes are not held up


class Span(ctypes.Structure):
    """Evenly spaced outputs: y[lo], y[lo + stride], ..., y[hi]."""
    _fields_ = [("lo", c_int64), ("hi", c_int64), ("stride", c_int64)]


class WallsContext(ctypes.Structure):
    """The robot's pipe walls as the kernel refreshes them (kernel.c's walls_t)."""
    _fields_ = [("fn", c_void_p), ("tables", c_void_p), ("block", c_void_p * 2), ("next", c_int),
                ("last_block", c_int), ("has_query", c_int), ("n", c_int64), ("queried", c_int64),
                ("centres", c_void_p), ("last", c_void_p), ("rows", c_void_p * 2), ("point", c_void_p),
                ("tangent", c_void_p), ("s", c_void_p), ("sides", c_void_p), ("walls", c_void_p)]


class FmusContext(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("members", c_void_p), ("n", c_int)]


class BusContext(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("s", c_void_p), ("o", c_void_p), ("calls", c_int64), ("host", c_void_p),
                ("host_ctx", c_void_p), ("resume_t", c_void_p), ("result", c_void_p), ("values", c_void_p),
                ("results", c_void_p)]


class RobotContext(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("arg", c_void_p * 2), ("res", c_void_p * 2), ("iw", c_void_p), ("w", c_void_p),
                ("cur", c_int), ("u_blk", c_void_p), ("h_blk", c_void_p), ("y_blk", c_void_p), ("acc", c_void_p),
                ("mean", c_void_p), ("nu", c_int64), ("ny", c_int64), ("h_block_max", c_double),
                ("refresh_every", c_int64), ("k", c_int64), ("walls_done", c_int), ("walls", WallsContext),
                ("t_ns", c_int64), ("clear", Span),
                ("normal", Span), ("min_clearance", c_double), ("force_limit", c_double), ("reach", c_double),
                ("margin", c_double), ("n_ends", c_int), ("ends", (c_double * 5) * 2), ("lengths", c_void_p),
                ("n_bodies", c_int64)]


class _Stage(ctypes.Structure):
    _fields_ = [("kind", c_int), ("comp", c_int), ("ctx", c_void_p), ("src", c_void_p), ("n_in", c_int64),
                ("n_out", c_int64), ("u", c_void_p), ("y", c_void_p)]


class _Kernel(ctypes.Structure):
    _fields_ = [("stages", c_void_p), ("n_stages", c_int), ("jacobi", c_int), ("check_finite", c_int),
                ("signals", c_void_p), ("U", c_void_p), ("src_all", c_void_p), ("n_inputs", c_int64),
                ("n_outputs", c_int64), ("t", c_int64), ("t0", c_int64), ("h", c_int64), ("stop", c_int64),
                ("host_next", c_int64), ("record_every", c_int64), ("row_t", c_void_p), ("rows_cap", c_int64),
                ("rows_n", c_int64), ("n_cols", c_int64), ("row_v", c_void_p), ("rec_y", c_void_p),
                ("rec_u", c_void_p), ("n_rec_y", c_int64), ("n_rec_u", c_int64), ("phase", c_int), ("pos", c_int),
                ("again", c_int), ("recording", c_int), ("step_t", c_int64), ("step_end", c_int64),
                ("steps", c_int64), ("component_steps", c_int64), ("failed_stage", c_int),
                ("failed_member", c_int), ("failed_call", c_int), ("failed_status", c_int)]


_LIB: Any = None


def library() -> Any:
    """The compiled kernel, or None without a C compiler."""
    global _LIB
    if _LIB is None:
        lib = loaded(SOURCE, FLAGS, {"kernel_size": _Kernel, "kernel_stage_size": _Stage,
                                     "kernel_robot_size": RobotContext})
        if lib is not None:
            lib.kernel_run.restype = c_int
            lib.kernel_run.argtypes = [POINTER(_Kernel), c_int64]
        _LIB = lib or False
    return _LIB or None


def address(a: np.ndarray) -> int:
    return a.ctypes.data


class Stage:
    """A plan entry's part in the kernel: its kind, its C context (kept alive here), and
    its Python side. push() before a kernel call hands Python's state to the context,
    pull() after it takes it back; handle(code, t, end) does what the kernel returned
    for (WALLS, INVARIANTS, BUS_HOST, BUS_FULL) in the step from t to end; failure(k)
    is the exception of a FAILED return (k: the kernel's structure)."""

    kind = 0
    ctx: ctypes.Structure

    def push(self) -> None:
        pass

    def pull(self) -> None:
        pass

    def handle(self, code: int, t_ns: int, end_ns: int) -> None:
        raise RuntimeError(f"the kernel returned {code} for a stage that does not take it")

    def failure(self, k: Any) -> Exception:
        return RuntimeError("a kernel stage failed")


class Kernel:
    """The kernel over a master's plan; None from `for_master` when an entry cannot take part."""

    def __init__(self, lib: Any, master: Master, stages: list[tuple[Any, Stage]]):
        self._lib, self.m = lib, master
        w = master.wiring
        self.stages = [s for _, s in stages]
        self._comp = [e.comp_index for e, _ in stages]
        arr = (_Stage * len(stages))()
        self._keep: list[Any] = [arr]
        for slot, (entry, stage) in zip(arr, stages):
            if stage.kind not in (FMUS, ROBOT, BUS):
                raise ValueError(f"kernel stage of kind {stage.kind!r}: the kernel steps FMUS, ROBOT and BUS only")
            slot.kind, slot.comp, slot.ctx = stage.kind, entry.comp_index, ctypes.addressof(stage.ctx)
            src = np.ascontiguousarray(entry.src, dtype=np.int64)
            self._keep.append(src)
            if not master._jacobi and src.size and stage.kind != FMUS:   # a batch gathers its own
                slot.src = address(src)
            slot.n_in, slot.n_out = entry.u.size, entry.y.size
            slot.u, slot.y = (address(entry.u) if entry.u.size else None), (address(entry.y) if entry.y.size else None)
        k = self.k = _Kernel()
        k.stages, k.n_stages = ctypes.addressof(arr), len(stages)
        k.jacobi, k.check_finite = int(master._jacobi), int(master.check_finite)
        src_all = np.ascontiguousarray(master._src_all, dtype=np.int64)
        self._keep.append(src_all)
        k.signals, k.U, k.src_all = address(master._signals), address(master._U), address(src_all)
        k.n_inputs, k.n_outputs = w.n_inputs, w.n_outputs
        k.h = master.step_ns
        self._kp = ctypes.byref(k)

    @classmethod
    def for_master(cls, master: Master) -> Kernel | None:
        lib = library()
        if lib is None or master.step_control is not None:
            return None
        stages = []
        for entry in master._plan:
            owner = getattr(entry.step, "__self__", None)
            offer = getattr(owner, "kernel_stage", None)
            stage = offer() if offer is not None else None
            if stage is None:
                return None
            stages.append((entry, stage))
        return cls(lib, master, stages)

    def run(self, stop_ns: int, writer: ResultWriter | None, record_every: int, progress: Any) -> None:
        """Steps of the master until stop_ns (or until a step the kernel does not take)."""
        m, k, lib, kp = self.m, self.k, self._lib, self._kp
        k.t, k.t0, k.stop, k.phase, k.again = m._t, m._t0, stop_ns, 0, 0
        k.record_every = record_every
        k.rec_y, k.rec_u = address(m._rec_y) if m._rec_y.size else None, address(m._rec_u) if m._rec_u.size else None
        k.n_rec_y, k.n_rec_u = m._rec_y.size, m._rec_u.size
        k.n_cols = k.n_rec_y + k.n_rec_u
        for s in self.stages:
            s.push()
        while True:
            raise_if_stopped()
            k.host_next = m._host_next
            until = stop_ns if progress is None else min(stop_ns, progress.next_ns)
            until = min(until, m._t + STEPS_PER_CALL * m.step_ns)
            self._rows(writer)
            steps, comp_steps = k.steps, k.component_steps
            try:
                rc = lib.kernel_run(kp, until)
            finally:
                self._returned(writer, steps, comp_steps)
            if rc != DONE:
                self._handle(rc, writer)
                continue
            if progress is not None:
                progress(m._t)
            if m._t >= stop_ns or m._t < until:   # the end, or a shorter last step: Python's
                return

    def _rows(self, writer: ResultWriter | None) -> None:
        k = self.k
        k.rows_n = 0
        if writer is None:
            k.row_t = k.row_v = None
            return
        t, v = writer.free_rows()
        k.row_t, k.row_v, k.rows_cap = address(t), address(v), len(t)

    def _returned(self, writer: ResultWriter | None, steps: int, comp_steps: int) -> None:
        """The kernel's counters, time, stages' state and rows into Python's objects (the
        rows even when a stage's own files fail: a full disk under the CAN log)."""
        m, k = self.m, self.k
        try:
            m.steps += k.steps - steps
            m.component_steps += k.component_steps - comp_steps
            m._t = k.t
            for comp, s in zip(self._comp, self.stages):
                try:
                    s.pull()
                except Exception as e:   # as the Python loop reports a component's failure
                    m._step_failed(e, comp, m._t, m.step_ns, None)
        finally:
            if writer is not None and k.rows_n:
                n, k.rows_n = k.rows_n, 0
                # a step stopped half way has begun its row after the finished ones: it moves
                # with them if committing them flushed the buffer
                partial = writer.free_rows()[1][n].copy() if k.phase == 1 and k.recording else None
                writer.commit_rows(n)
                if partial is not None:
                    writer.next_row()[:] = partial

    def _handle(self, rc: int, writer: ResultWriter | None) -> None:
        m, k = self.m, self.k
        t, end = k.step_t, k.step_end
        if rc == HOST:
            m._call_host(m._t)
        elif rc == ROWS:
            pass                            # committed (and flushed) by _returned
        elif rc == NONFINITE:
            m._check_outputs(t, end - t)    # raises; if not, the kernel ends the step when called again
        elif rc == FAILED:
            pos = k.failed_stage
            self._fail(self.stages[pos].failure(k), pos, writer, counted=True)
        else:
            pos = k.pos if rc != INVARIANTS else k.pos - 1
            try:
                self.stages[pos].handle(rc, t, end)
            except Exception as e:
                self._fail(e, pos, writer, counted=False)
            for s in self.stages:
                s.push()

    def _fail(self, e: Exception, pos: int, writer: ResultWriter | None, counted: bool) -> None:
        """A stage's failure as the Python loop reports it, the step's row written."""
        m, k = self.m, self.k
        if not counted:
            m.component_steps += 1
        if writer is None or not k.recording:
            m._step_failed(e, self._comp[pos], k.step_t, k.step_end - k.step_t, None)
            return
        try:
            m._step_failed(e, self._comp[pos], k.step_t, k.step_end - k.step_t, writer.next_row())
        finally:
            writer.commit(k.step_t)
