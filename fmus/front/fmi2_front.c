/*
 * triwheel's FMI 2.0 front: the shared library an importer loads from a triwheel FMU.
 *
 * pythonfmu's own library travels beside it as <id>_pythonfmu.so (FRONT_SUFFIX) and does all
 * the work except the three calls a master makes at every communication point: fmi2SetReal,
 * fmi2GetReal and fmi2DoStep. Those this front hands straight to the Python slave's set_real,
 * get_real and do_step, skipping pythonfmu's C++ layer (a std::function, Py_BuildValue per
 * value, a method looked up by name and three strings built for the log queue per call).
 * Values cross as Python floats both ways, so results are the same bit for bit.
 *
 * The slave is handed over by the FMU's Python glue (fmus/glue.py, HANDOVER_MODULE): after
 * pythonfmu's fmi2Instantiate (or fmi2Reset) returns, the front takes the slave the glue
 * registered last, if its instance name matches; otherwise (or for an FMU without the glue's
 * protocol) every call goes to pythonfmu unchanged. Messages the slave logs are passed to the
 * importer's logger as pythonfmu passes them (same debug-logging switch and categories), and a
 * Python exception is reported as pythonfmu reports it (fmi2Fatal, "Fatal py exception ...").
 *
 * Everything else is forwarded. Built by fmus/front.py with the stable ABI of Python 3.8; like
 * pythonfmu's library it takes the Python symbols from the process (a Python host, or libpython
 * preloaded). docs/fmus.md says why this exists and how to build without it.
 */
#define Py_LIMITED_API 0x03080000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define FRONT_SUFFIX "_pythonfmu.so"
#define HANDOVER_MODULE "triwheel_fmi_front"
#define PROTOCOL_ATTRIBUTE "fmi_front_protocol"
#define PROTOCOL 1L
#define MAX_CATEGORIES 16

/* pythonfmu's functions, resolved once per loaded front */
#define FMI2_FUNCTIONS(X) \
    X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode) \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) \
    X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative) \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus) \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define X(name) fmi2##name##TYPE* name;
    FMI2_FUNCTIONS(X)
#undef X
    void (*finalize)(void);
    void* lib;                        /* pythonfmu's library, closed when the front is unloaded */
    char error[4400];                 /* why the front cannot work (empty: it can) */
} real;
static pthread_once_t real_once = PTHREAD_ONCE_INIT;

typedef struct {
    fmi2Component c;                  /* pythonfmu's component */
    char* name;
    char* resources;                  /* the resource folder as pythonfmu gives it to the slave */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int debug_logging;
    int n_categories;
    char* categories[MAX_CATEGORIES];
    /* the fast path: NULL slave means everything is forwarded */
    PyObject* slave;
    PyObject* set_real;
    PyObject* get_real;
    PyObject* do_step;
    PyObject* log_queue;
    int dead;                         /* a fast call ended in fmi2Fatal */
    int stepped;                      /* a fast doStep ran: the step status below is ours */
    fmi2Real last_successful_time;
    int wants_to_terminate;
} Front;

static void anchor(void) {}

static void load_real(void)
{
    Dl_info info;
    if (!dladdr((void*)&anchor, &info) || !info.dli_fname) {
        snprintf(real.error, sizeof real.error, "triwheel front: cannot find its own file");
        return;
    }
    size_t n = strlen(info.dli_fname);
    if (n < 3 || strcmp(info.dli_fname + n - 3, ".so") != 0) {
        snprintf(real.error, sizeof real.error, "triwheel front: unexpected file name %s", info.dli_fname);
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%.*s%s", (int)(n - 3), info.dli_fname, FRONT_SUFFIX);
    void* lib = real.lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(real.error, sizeof real.error, "triwheel front: cannot load %s: %s", path, dlerror());
        return;
    }
#define X(name) \
    if (!(real.name = (fmi2##name##TYPE*)dlsym(lib, "fmi2" #name))) { \
        snprintf(real.error, sizeof real.error, "triwheel front: %s has no fmi2" #name, path); \
        return; \
    }
    FMI2_FUNCTIONS(X)
#undef X
    real.finalize = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
}

/* The importer unloads the front: pythonfmu's library goes with it, as it went before the front. */
__attribute__((destructor)) static void unload_real(void)
{
    if (real.lib)
        dlclose(real.lib);
}

/* -- logging as pythonfmu's Fmi2Logger does it -------------------------------------------- */
static void log_message(Front* f, fmi2Status status, const char* category, const char* message)
{
    if (!f->debug_logging || !f->logger)
        return;
    if (f->n_categories) {
        int found = 0;
        for (int i = 0; i < f->n_categories && !found; i++)
            found = strcmp(f->categories[i], category) == 0;
        if (!found)
            return;
    }
    f->logger(f->env, f->name, status, category, message);
}

static void set_categories(Front* f, int on, size_t n, const fmi2String categories[])
{
    for (int i = 0; i < f->n_categories; i++)
        free(f->categories[i]);
    f->n_categories = 0;
    f->debug_logging = on;
    for (size_t i = 0; i < n && i < MAX_CATEGORIES; i++)
        f->categories[f->n_categories++] = strdup(categories[i] ? categories[i] : "");
}

/* The slave's queued messages (pythonfmu's Fmi2Slave.log) to the logger, then the queue cleared. */
static void forward_log_queue(Front* f)
{
    Py_ssize_t n = PyList_Size(f->log_queue);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* item = PyList_GetItem(f->log_queue, i); /* borrowed */
        PyObject* msg = PyObject_GetAttrString(item, "msg");
        PyObject* cat = PyObject_GetAttrString(item, "category");
        PyObject* st = PyObject_GetAttrString(item, "status");
        PyObject* msg_b = msg ? PyUnicode_AsUTF8String(msg) : NULL;
        PyObject* cat_b = (cat && cat != Py_None) ? PyUnicode_AsUTF8String(cat) : NULL;
        long status = st ? PyLong_AsLong(st) : (long)fmi2Error;
        PyErr_Clear();
        log_message(f, (fmi2Status)status, cat_b ? PyBytes_AsString(cat_b) : "",
                    msg_b ? PyBytes_AsString(msg_b) : "");
        Py_XDECREF(msg_b);
        Py_XDECREF(cat_b);
        Py_XDECREF(msg);
        Py_XDECREF(cat);
        Py_XDECREF(st);
    }
    if (n > 0)
        PyList_SetSlice(f->log_queue, 0, n, NULL);
}

/* The Python error of a fast call, reported as pythonfmu's handle_py_exception does. */
static fmi2Status fail(Front* f, const char* what)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);   /* KeyError(987) rather than pythonfmu's (987,) */
    forward_log_queue(f);
    PyObject* repr = value ? PyObject_Repr(value) : NULL;
    PyObject* repr_b = repr ? PyUnicode_AsUTF8String(repr) : NULL;
    PyErr_Clear();
    size_t len = 64 + strlen(what) + (repr_b ? strlen(PyBytes_AsString(repr_b)) : 16);
    char* text = malloc(len);
    if (text) {
        snprintf(text, len, "Fatal py exception encountered: %s\n%s", what,
                 repr_b ? PyBytes_AsString(repr_b) : "unknown error");
        log_message(f, fmi2Fatal, "", text);
        free(text);
    }
    Py_XDECREF(repr_b);
    Py_XDECREF(repr);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    f->dead = 1;
    return fmi2Fatal;
}

/* A new tuple of the n value references (vr) or of the n values as Python floats (value): the
 * other pointer is NULL. NULL with a Python error set on failure. */
static PyObject* tuple_of(size_t n, const fmi2ValueReference vr[], const fmi2Real value[])
{
    PyObject* t = PyTuple_New((Py_ssize_t)n);
    for (size_t i = 0; t && i < n; i++) {
        PyObject* item = vr ? PyLong_FromUnsignedLong(vr[i]) : PyFloat_FromDouble(value[i]);
        if (!item || PyTuple_SetItem(t, (Py_ssize_t)i, item) < 0)
            Py_CLEAR(t);
    }
    return t;
}

/* -- the handover ------------------------------------------------------------------------ */
static void drop_slave(Front* f)
{
    Py_CLEAR(f->set_real);
    Py_CLEAR(f->get_real);
    Py_CLEAR(f->do_step);
    Py_CLEAR(f->log_queue);
    Py_CLEAR(f->slave);
}

/* The resource location as pythonfmu decodes it for the slave: "%20" as a space, "file://" dropped. */
static char* decode_location(const char* uri)
{
    char* out = malloc(strlen(uri ? uri : "") + 1);
    if (!out)
        return NULL;
    char* o = out;
    for (const char* s = uri ? uri : ""; *s;) {
        if (strncmp(s, "%20", 3) == 0) {
            *o++ = ' ';
            s += 3;
        } else {
            *o++ = *s++;
        }
    }
    *o = 0;
    char* scheme = strstr(out, "file://");
    if (scheme)
        memmove(scheme, scheme + 7, strlen(scheme + 7) + 1);
    return out;
}

/* 1 if obj.attr is the string expected (GIL held; a missing attribute is not an error here). */
static int attribute_is(PyObject* obj, const char* attr, const char* expected)
{
    PyObject* value = PyObject_GetAttrString(obj, attr);
    PyObject* bytes = value ? PyUnicode_AsUTF8String(value) : NULL;
    int same = bytes && expected && strcmp(PyBytes_AsString(bytes), expected) == 0;
    Py_XDECREF(bytes);
    Py_XDECREF(value);
    PyErr_Clear();
    return same;
}

/* Take the slave the glue registered last (GIL held) if it is this instance's: the same instance
 * name and resource folder, and the glue's protocol. Otherwise the fast path stays off. */
static void take_slave(Front* f)
{
    drop_slave(f);
    PyObject* module = PyImport_AddModule(HANDOVER_MODULE); /* borrowed; created empty if absent */
    PyObject* ref = module ? PyObject_GetAttrString(module, "last") : NULL;
    PyObject* slave = (ref && ref != Py_None) ? PyObject_CallObject(ref, NULL) : NULL; /* a weakref */
    if (module)
        PyObject_SetAttrString(module, "last", Py_None);
    Py_XDECREF(ref);
    PyObject* protocol = slave && slave != Py_None ? PyObject_GetAttrString(slave, PROTOCOL_ATTRIBUTE) : NULL;
    int ok = protocol && PyLong_AsLong(protocol) == PROTOCOL && attribute_is(slave, "instance_name", f->name) &&
             attribute_is(slave, "resources", f->resources);
    Py_XDECREF(protocol);
    if (ok) {
        f->set_real = PyObject_GetAttrString(slave, "set_real");
        f->get_real = PyObject_GetAttrString(slave, "get_real");
        f->do_step = PyObject_GetAttrString(slave, "do_step");
        f->log_queue = PyObject_CallMethod(slave, "_get_log_queue", NULL);
        if (f->set_real && f->get_real && f->do_step && f->log_queue && PyList_Check(f->log_queue)) {
            f->slave = slave;
            slave = NULL;
        } else {
            drop_slave(f);
        }
    }
    Py_XDECREF(slave);
    PyErr_Clear();
}

/* -- the FMI functions ------------------------------------------------------------------- */
#define FRONT(c) ((Front*)(c))

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pthread_once(&real_once, load_real);
    if (real.error[0] || !real.Instantiate) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "", real.error);
        return NULL;
    }
    fmi2Component c = real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                                       visible, loggingOn);
    if (!c)
        return NULL;
    Front* f = calloc(1, sizeof *f);
    if (!f) {
        real.FreeInstance(c);
        return NULL;
    }
    f->c = c;
    f->name = strdup(instanceName ? instanceName : "");
    f->resources = decode_location(fmuResourceLocation);
    f->logger = functions ? functions->logger : NULL;
    f->env = functions ? functions->componentEnvironment : NULL;
    f->debug_logging = loggingOn == fmi2True;
    PyGILState_STATE g = PyGILState_Ensure();
    take_slave(f);
    PyGILState_Release(g);
    return f;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return;
    Front* f = FRONT(c);
    PyGILState_STATE g = PyGILState_Ensure();
    drop_slave(f);
    PyGILState_Release(g);
    real.FreeInstance(f->c);
    set_categories(f, 0, 0, NULL);
    free(f->name);
    free(f->resources);
    free(f);
}

/* pythonfmu's extra export: the importer releases the interpreter handle before unloading */
__attribute__((visibility("default"))) void finalizePythonInterpreter(void)
{
    if (real.finalize)
        real.finalize();
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    set_categories(FRONT(c), loggingOn == fmi2True, n, categories);
    return real.SetDebugLogging(FRONT(c)->c, loggingOn, n, categories);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Front* f = FRONT(c);
    fmi2Status s = real.Reset(f->c);     /* pythonfmu makes a new Python slave */
    PyGILState_STATE g = PyGILState_Ensure();
    take_slave(f);
    PyGILState_Release(g);
    f->dead = f->stepped = f->wants_to_terminate = 0;
    return s;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Front* f = FRONT(c);
    if (!f->slave)
        return real.SetReal(f->c, vr, nvr, value);
    if (f->dead)
        return fmi2Fatal;
    PyGILState_STATE g = PyGILState_Ensure();
    fmi2Status status = fmi2OK;
    PyObject* vrs = tuple_of(nvr, vr, NULL);
    PyObject* values = vrs ? tuple_of(nvr, NULL, value) : NULL;
    PyObject* res = (vrs && values) ? PyObject_CallFunctionObjArgs(f->set_real, vrs, values, NULL) : NULL;
    Py_XDECREF(vrs);
    Py_XDECREF(values);
    if (!res)
        status = fail(f, "[setReal] PyObject_CallMethod");
    else {
        Py_DECREF(res);
        forward_log_queue(f);
    }
    PyGILState_Release(g);
    return status;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Front* f = FRONT(c);
    if (!f->slave)
        return real.GetReal(f->c, vr, nvr, value);
    if (f->dead)
        return fmi2Fatal;
    PyGILState_STATE g = PyGILState_Ensure();
    fmi2Status status = fmi2OK;
    PyObject* vrs = tuple_of(nvr, vr, NULL);
    PyObject* res = vrs ? PyObject_CallFunctionObjArgs(f->get_real, vrs, NULL) : NULL;
    Py_XDECREF(vrs);
    if (res && PyList_Check(res) && PyList_Size(res) == (Py_ssize_t)nvr) {
        for (size_t i = 0; i < nvr; i++) {
            value[i] = PyFloat_AsDouble(PyList_GetItem(res, (Py_ssize_t)i));
            if (value[i] == -1.0 && PyErr_Occurred())
                break;                               /* not a number: reported below */
        }
    } else if (res) {
        PyErr_Format(PyExc_TypeError, "get_real returned %R, expected a list of %zu numbers", res, nvr);
    }
    Py_XDECREF(res);
    if (PyErr_Occurred())
        status = fail(f, "[getReal] PyObject_CallMethod");
    else
        forward_log_queue(f);
    PyGILState_Release(g);
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Front* f = FRONT(c);
    if (!f->slave)
        return real.DoStep(f->c, t, h, noSetFMUStatePriorToCurrentPoint);
    if (f->dead)
        return fmi2Fatal;
    PyGILState_STATE g = PyGILState_Ensure();
    fmi2Status status;
    PyObject* pt = PyFloat_FromDouble(t);
    PyObject* ph = PyFloat_FromDouble(h);
    PyObject* res = (pt && ph) ? PyObject_CallFunctionObjArgs(f->do_step, pt, ph, NULL) : NULL;
    Py_XDECREF(pt);
    Py_XDECREF(ph);
    int ok = res ? PyObject_IsTrue(res) : -1;
    Py_XDECREF(res);
    if (ok < 0) {
        status = fail(f, "[doStep] PyObject_CallMethod");
    } else {
        forward_log_queue(f);
        /* as pythonfmu's fmi2DoStep: false is fmi2Discard, and the FMU wants to terminate */
        f->stepped = 1;
        f->last_successful_time = ok ? t + h : t;
        f->wants_to_terminate = f->wants_to_terminate || !ok;
        status = ok ? fmi2OK : fmi2Discard;
    }
    PyGILState_Release(g);
    return status;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value)
{
    Front* f = FRONT(c);
    if (f->stepped && s == fmi2LastSuccessfulTime) {
        *value = f->last_successful_time;
        return fmi2OK;
    }
    return real.GetRealStatus(f->c, s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value)
{
    Front* f = FRONT(c);
    if (f->stepped && s == fmi2Terminated) {
        *value = f->wants_to_terminate ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return real.GetBooleanStatus(f->c, s, value);
}

/* -- forwarded unchanged ----------------------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop)
{ return real.SetupExperiment(FRONT(c)->c, tolDef, tol, start, stopDef, stop); }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return real.EnterInitializationMode(FRONT(c)->c); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return real.ExitInitializationMode(FRONT(c)->c); }
fmi2Status fmi2Terminate(fmi2Component c) { return real.Terminate(FRONT(c)->c); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{ return real.GetInteger(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{ return real.GetBoolean(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ return real.GetString(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{ return real.SetInteger(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{ return real.SetBoolean(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{ return real.SetString(FRONT(c)->c, vr, n, v); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { return real.GetFMUstate(FRONT(c)->c, s); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return real.SetFMUstate(FRONT(c)->c, s); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { return real.FreeFMUstate(FRONT(c)->c, s); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n)
{ return real.SerializedFMUstateSize(FRONT(c)->c, s, n); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ return real.SerializeFMUstate(FRONT(c)->c, s, b, n); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
{ return real.DeSerializeFMUstate(FRONT(c)->c, b, n, s); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{ return real.GetDirectionalDerivative(FRONT(c)->c, u, nu, z, nz, du, dz); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{ return real.SetRealInputDerivatives(FRONT(c)->c, vr, n, order, v); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{ return real.GetRealOutputDerivatives(FRONT(c)->c, vr, n, order, v); }
fmi2Status fmi2CancelStep(fmi2Component c) { return real.CancelStep(FRONT(c)->c); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v)
{ return real.GetStatus(FRONT(c)->c, s, v); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v)
{ return real.GetIntegerStatus(FRONT(c)->c, s, v); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v)
{ return real.GetStringStatus(FRONT(c)->c, s, v); }
