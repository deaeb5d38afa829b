/* Instruction counts of the co-simulation's parts under callgrind (cosim/bench_parts.py),
 * as the Python extension module cosim_bench_probe.
 *
 * start() and stop() switch callgrind's counting on and off by client request, which
 * takes effect at once (callgrind_control from outside waits for callgrind's next poll).
 * part_<name>(fn, *args, **kwargs) calls fn inside a C function of its own, so that the
 * part's count is that function's inclusive count. Outside valgrind a client request is
 * a few instructions that do nothing. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <valgrind/callgrind.h>

static PyObject *start(PyObject *self, PyObject *unused) {
    CALLGRIND_START_INSTRUMENTATION;
    Py_RETURN_NONE;
}

static PyObject *stop(PyObject *self, PyObject *unused) {
    CALLGRIND_STOP_INSTRUMENTATION;
    Py_RETURN_NONE;
}

/* noipa: gcc must neither fold the identical bodies into one symbol nor inline them. */
#define PART(name)                                                                          \
    __attribute__((noinline, noipa)) static PyObject *part_##name(                         \
        PyObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames) {      \
        if (nargs < 1) {                                                                   \
            PyErr_SetString(PyExc_TypeError, "part_" #name "(fn, *args): fn is missing");  \
            return NULL;                                                                   \
        }                                                                                  \
        return PyObject_Vectorcall(args[0], args + 1, nargs - 1, kwnames);                 \
    }

PART(fmus)
PART(robot)
PART(walls)
PART(invariants)
PART(bus)
PART(gait)
PART(writer)
PART(calibration)
PART(calibration_loop)

#define ENTRY(name) {"part_" #name, (PyCFunction)(void (*)(void))part_##name, METH_FASTCALL | METH_KEYWORDS, NULL}

static PyMethodDef methods[] = {
    {"start", start, METH_NOARGS, "callgrind: count from here"},
    {"stop", stop, METH_NOARGS, "callgrind: stop counting"},
    ENTRY(fmus), ENTRY(robot), ENTRY(walls), ENTRY(invariants), ENTRY(bus), ENTRY(gait), ENTRY(writer),
    ENTRY(calibration), ENTRY(calibration_loop),
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_bench_probe", NULL, -1, methods};

PyMODINIT_FUNC PyInit_cosim_bench_probe(void) { return PyModule_Create(&module); }
