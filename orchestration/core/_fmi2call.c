/*
 * triwheel.orchestration.core._fmi2call: the master's three per-step FMI calls without ctypes.
 *
 * fmi2SetReal, fmi2GetReal and fmi2DoStep of one loaded FMU instance, called through their
 * function pointers (taken from fmpy's loaded library): a ctypes call costs ~2 200 instructions
 * in libffi and argument conversion, plus packing and unpacking the values; this costs a few
 * hundred. Optional: fmu_slave.py falls back to ctypes when the module is not built.
 *
 *   calls = Calls(set_real, get_real, do_step, component, keep_gil)   # addresses as ints
 *   refs = calls.refs([vr, ...])            # a handle for one list of value references
 *   calls.set_real(refs, values)            # values: a sequence of floats, as many as refs
 *   calls.get_real(refs, None) -> list      # the second argument is unused (one call shape)
 *   calls.do_step(t, h)
 *   calls.close()                           # before the instance is freed: later calls raise
 *
 * A status above fmi2Warning raises StatusError(status). keep_gil: call without releasing the
 * GIL (Python-hosted FMUs, as ctypes.PyDLL), and raise a Python error the FMU left set. The
 * function pointers are only valid while the FMU's library and instance live: the owner calls
 * close() before freeing them, after which every call raises RuntimeError naming the call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <stdlib.h>

typedef unsigned int fmi2ValueReference;
typedef int (*SetRealFn)(void*, const fmi2ValueReference*, size_t, const double*);
typedef int (*GetRealFn)(void*, const fmi2ValueReference*, size_t, double*);
typedef int (*DoStepFn)(void*, double, double, int);

#define FMI2_WARNING 1
#define FMI2_TRUE 1

static PyObject* StatusError;

/* Run the FMU call `call` (it sets status), without the GIL unless the FMU is Python-hosted. */
#define CALL_FMU(self, call)                          \
    do {                                              \
        if ((self)->keep_gil) {                       \
            call;                                     \
        } else {                                      \
            Py_BEGIN_ALLOW_THREADS call;              \
            Py_END_ALLOW_THREADS                      \
        }                                             \
    } while (0)

typedef struct {
    size_t n;
    fmi2ValueReference* vr;
    double* values;
} Refs;

typedef struct {
    PyObject_HEAD
    SetRealFn set_real;
    GetRealFn get_real;
    DoStepFn do_step;
    void* component;
    int keep_gil;
    int closed;                       /* close() was called: the pointers are gone */
    Py_ssize_t n_refs;
    Refs* refs;
} Calls;

static void* address(PyObject* obj, const char* what)
{
    void* p = PyLong_AsVoidPtr(obj);
    if (!p && !PyErr_Occurred())
        PyErr_Format(PyExc_ValueError, "Calls: %s is a null pointer", what);
    return p;
}

static int Calls_init(Calls* self, PyObject* args, PyObject* kwds)
{
    PyObject *set_real, *get_real, *do_step, *component;
    int keep_gil;
    if (!PyArg_ParseTuple(args, "OOOOp", &set_real, &get_real, &do_step, &component, &keep_gil))
        return -1;
    if (!(self->set_real = (SetRealFn)address(set_real, "fmi2SetReal")) ||
        !(self->get_real = (GetRealFn)address(get_real, "fmi2GetReal")) ||
        !(self->do_step = (DoStepFn)address(do_step, "fmi2DoStep")) ||
        !(self->component = address(component, "the component")))
        return -1;
    self->keep_gil = keep_gil;
    return 0;
}

static void Calls_dealloc(Calls* self)
{
    for (Py_ssize_t i = 0; i < self->n_refs; i++) {
        free(self->refs[i].vr);
        free(self->refs[i].values);
    }
    free(self->refs);
    Py_TYPE(self)->tp_free((PyObject*)self);
}

/* 1 if the calls can be made, else 0 with RuntimeError set naming the call. */
static int usable(Calls* self, const char* call)
{
    if (self->closed) {
        PyErr_Format(PyExc_RuntimeError, "%s called after the FMU instance was freed (Calls.close)", call);
        return 0;
    }
    if (!self->component) {
        PyErr_SetString(PyExc_RuntimeError, "Calls: not initialised");
        return 0;
    }
    return 1;
}

/* The handle's Refs, or NULL with an error set. */
static Refs* handle(Calls* self, PyObject* obj, const char* call)
{
    if (!usable(self, call))
        return NULL;
    Py_ssize_t i = PyLong_AsSsize_t(obj);
    if (i < 0 || i >= self->n_refs) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_IndexError, "Calls: unknown value-reference handle");
        return NULL;
    }
    return &self->refs[i];
}

/* NULL (error set) if the call failed, Py_None (new reference) otherwise. */
static PyObject* outcome(Calls* self, int status)
{
    if (self->keep_gil && PyErr_Occurred())
        return NULL;
    if (status > FMI2_WARNING) {
        PyObject* code = PyLong_FromLong(status);
        if (code) {
            PyErr_SetObject(StatusError, code);
            Py_DECREF(code);
        }
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyObject* Calls_refs(Calls* self, PyObject* seq)
{
    PyObject* fast = PySequence_Fast(seq, "Calls.refs: expected a sequence of value references");
    if (!fast)
        return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    Refs r = {(size_t)n, calloc(n ? n : 1, sizeof(fmi2ValueReference)), calloc(n ? n : 1, sizeof(double))};
    Refs* grown = realloc(self->refs, (self->n_refs + 1) * sizeof(Refs));
    if (!r.vr || !r.values || !grown) {
        free(r.vr);
        free(r.values);
        if (grown)
            self->refs = grown;
        Py_DECREF(fast);
        return PyErr_NoMemory();
    }
    self->refs = grown;
    for (Py_ssize_t i = 0; i < n; i++) {
        unsigned long v = PyLong_AsUnsignedLong(PySequence_Fast_GET_ITEM(fast, i));
        if (PyErr_Occurred()) {
            free(r.vr);
            free(r.values);
            Py_DECREF(fast);
            return NULL;
        }
        r.vr[i] = (fmi2ValueReference)v;
    }
    Py_DECREF(fast);
    self->refs[self->n_refs] = r;
    return PyLong_FromSsize_t(self->n_refs++);
}

static PyObject* Calls_set_real(Calls* self, PyObject* const* args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "Calls.set_real(refs, values)");
        return NULL;
    }
    Refs* r = handle(self, args[0], "fmi2SetReal");
    if (!r)
        return NULL;
    PyObject* fast = PySequence_Fast(args[1], "Calls.set_real: values must be a sequence");
    if (!fast)
        return NULL;
    if ((size_t)PySequence_Fast_GET_SIZE(fast) != r->n) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "Calls.set_real: %zu values for %zu value references",
                     (size_t)PySequence_Fast_GET_SIZE(fast), r->n);
        return NULL;
    }
    PyObject** items = PySequence_Fast_ITEMS(fast);
    for (size_t i = 0; i < r->n; i++) {
        r->values[i] = PyFloat_AsDouble(items[i]);
        if (r->values[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return NULL;
        }
    }
    Py_DECREF(fast);
    int status;
    CALL_FMU(self, status = self->set_real(self->component, r->vr, r->n, r->values));
    return outcome(self, status);
}

static PyObject* Calls_get_real(Calls* self, PyObject* const* args, Py_ssize_t nargs)
{
    if (nargs < 1 || nargs > 2) {
        PyErr_SetString(PyExc_TypeError, "Calls.get_real(refs[, unused])");
        return NULL;
    }
    Refs* r = handle(self, args[0], "fmi2GetReal");
    if (!r)
        return NULL;
    int status;
    CALL_FMU(self, status = self->get_real(self->component, r->vr, r->n, r->values));
    PyObject* ok = outcome(self, status);
    if (!ok)
        return NULL;
    Py_DECREF(ok);
    PyObject* out = PyList_New((Py_ssize_t)r->n);
    for (size_t i = 0; out && i < r->n; i++) {
        PyObject* v = PyFloat_FromDouble(r->values[i]);
        if (!v) {
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, (Py_ssize_t)i, v);
    }
    return out;
}

static PyObject* Calls_do_step(Calls* self, PyObject* const* args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "Calls.do_step(t, h)");
        return NULL;
    }
    if (!usable(self, "fmi2DoStep"))
        return NULL;
    double t = PyFloat_AsDouble(args[0]);
    if (t == -1.0 && PyErr_Occurred())
        return NULL;
    double h = PyFloat_AsDouble(args[1]);
    if (h == -1.0 && PyErr_Occurred())
        return NULL;
    int status;
    CALL_FMU(self, status = self->do_step(self->component, t, h, FMI2_TRUE));
    return outcome(self, status);
}

static PyObject* Calls_close(Calls* self, PyObject* unused)
{
    (void)unused;
    self->closed = 1;
    self->set_real = NULL;
    self->get_real = NULL;
    self->do_step = NULL;
    self->component = NULL;
    Py_RETURN_NONE;
}

static PyMethodDef Calls_methods[] = {
    {"close", (PyCFunction)Calls_close, METH_NOARGS, "Forget the FMU's functions: later calls raise."},
    {"refs", (PyCFunction)Calls_refs, METH_O, "A handle for a list of value references."},
    {"set_real", (PyCFunction)(void (*)(void))Calls_set_real, METH_FASTCALL, "fmi2SetReal(refs, values)."},
    {"get_real", (PyCFunction)(void (*)(void))Calls_get_real, METH_FASTCALL, "fmi2GetReal(refs) as a list."},
    {"do_step", (PyCFunction)(void (*)(void))Calls_do_step, METH_FASTCALL, "fmi2DoStep(t, h, fmi2True)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject CallsType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "triwheel.orchestration.core._fmi2call.Calls",
    .tp_doc = "fmi2SetReal, fmi2GetReal and fmi2DoStep of one FMU instance, called directly.",
    .tp_basicsize = sizeof(Calls),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Calls_init,
    .tp_dealloc = (destructor)Calls_dealloc,
    .tp_methods = Calls_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fmi2call", "The master's per-step FMI calls without ctypes.", -1, NULL,
};

PyMODINIT_FUNC PyInit__fmi2call(void)
{
    if (PyType_Ready(&CallsType) < 0)
        return NULL;
    PyObject* m = PyModule_Create(&module);
    if (!m)
        return NULL;
    StatusError = PyErr_NewException("triwheel.orchestration.core._fmi2call.StatusError", NULL, NULL);
    Py_INCREF(&CallsType);
    if (!StatusError || PyModule_AddObject(m, "Calls", (PyObject*)&CallsType) < 0 ||
        PyModule_AddObject(m, "StatusError", StatusError) < 0) {
        Py_XDECREF(StatusError);
        Py_DECREF(&CallsType);
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(StatusError);     /* one reference kept for raising */
    return m;
}
