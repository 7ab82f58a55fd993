/*
 * triwheel's FMI 2.0 front: the shared library an importer loads from a triwheel FMU.
 *
 * pythonfmu's own library travels beside it as <id>_pythonfmu.so (FRONT_SUFFIX) and runs the
 * Python slave; every FMI call is forwarded to it. The front sits between the importer and it,
 * and does for every host what pythonfmu 0.7.0 does not:
 *
 * - Messages as data: every message to the host's logger, the front's own and pythonfmu's, is
 *   passed as the argument of a "%s" format, never as the format itself (FMI 2.0's logger is
 *   printf-like; a '%' in a parameter value or a file name must not be read as a conversion).
 *   pythonfmu also passes its own component instead of the host's componentEnvironment; the
 *   front passes the host's.
 * - Exit: where pythonfmu started Python itself (a C host), Python is finalized from a C exit
 *   handler registered again after every instantiate, exitInitializationMode, first doStep,
 *   terminate and free, so it runs before the exit-time destructors of the extension modules
 *   loaded by then (scipy's); the front pins itself in memory so that a host's dlclose does not
 *   take the handler away. pythonfmu alone finalizes from a static destructor registered when
 *   its library was loaded, after those destructors ran: a crash at exit in most runs.
 * - Thread states: a host thread that has no Python thread state (a C host's) is given one that
 *   it keeps, so that each call takes the GIL instead of creating and destroying a thread state.
 * - FMI 2.0 state machine: each instance's state is tracked; a call in the wrong state, or any
 *   call after fmi2Fatal, returns fmi2Error with a message (pythonfmu crashes or runs it).
 * - Checks of the host's arguments: the GUID at fmi2Instantiate against the model description's;
 *   FMU states only those this instance handed out (an unknown pointer is fmi2Error, not a
 *   crash), and fmi2FreeFMUstate sets *FMUstate to NULL.
 * - Refusals: a call the slave refuses (fmus/front_contract.py) returns fmi2Error with the reason
 *   logged under "logStatusError" (pythonfmu has only fmi2Fatal and fmi2Discard).
 * - Resources: the resource URI is decoded fully (RFC 3986 percent-encoding, file://localhost);
 *   a missing resource folder is an error at instantiate, not a crash; pythonfmu is given a
 *   path it can use whatever characters the folder's name has.
 *
 * The slave's refusal list is handed over by the FMU's glue (fmus/glue.py) through the module
 * HANDOVER_MODULE; the contract's Python side is fmus/front_contract.py, whose names the
 * #defines below repeat. Built by fmus/front.py with the stable ABI of Python 3.8; like
 * pythonfmu's library it takes the Python symbols from the process (a Python host, or
 * libpython preloaded). docs/fmus.md says why this exists and how to build without it.
 */
#define Py_LIMITED_API 0x03080000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "fmi2_table.h"

/* the contract (fmus/front_contract.py) */
#define FRONT_SUFFIX "_pythonfmu.so"
/* this file's own name ends so (the loader, <id>.so, loads it) */
#define OWN_SUFFIX "_front.so"
#define HANDOVER_MODULE "triwheel_fmi_front"
#define PROTOCOL_ATTRIBUTE "fmi_front_protocol"
#define PROTOCOL 2L
#define REFUSALS_ATTRIBUTE "fmi_front_refusals"
#define ERROR_CATEGORY "logStatusError"
#define FINALIZE_SYMBOL "finalizePythonInterpreter"
/* the owner of the interpreter publishes its exit-handler registration here (a capsule) */
#define EXIT_HANDLER_ATTRIBUTE "exit_handler"
#define EXIT_HANDLER_CAPSULE HANDOVER_MODULE ".exit_handler"
/* the largest modelDescription.xml read for the GUID check */
#define MODEL_DESCRIPTION_LIMIT (16 << 20)

/* pythonfmu's functions (fmi2_table.h), resolved once per loaded front */

static struct {
#define X(name) fmi2##name##TYPE* name;
    FMI2_FUNCTIONS(X)
#undef X
    void (*finalize)(void);
    void* lib;                        /* pythonfmu's library, closed when the front is unloaded */
    char error[4400];                 /* why the front cannot work (empty: it can) */
} real;
static pthread_once_t real_once = PTHREAD_ONCE_INIT;

/* The FMI 2.0 co-simulation states (one bit each, so that a set of them is a mask). A doStep
 * runs to its end, so stepInProgress and stepCanceled never last beyond a call. */
enum {
    INSTANTIATED = 1, INITIALIZATION_MODE = 2, STEP_COMPLETE = 4, STEP_FAILED = 8, TERMINATED = 16,
    ERROR_STATE = 32, FATAL_STATE = 64,
};
#define ANY_STATE (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
/* FMI 2.0 allows reading from initialization mode on; the front also answers in the instantiated
 * state, where the values are the start values (hosts read parameters there, triwheel's among them) */
#define READABLE (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
#define SETTABLE (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE)

static const char* state_name(int state)
{
    switch (state) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "initialization mode";
    case STEP_COMPLETE: return "step complete";
    case STEP_FAILED: return "step failed (after fmi2Discard)";
    case TERMINATED: return "terminated";
    case ERROR_STATE: return "error (after fmi2Error: only fmi2Reset, fmi2FreeInstance and reading remain)";
    default: return "fatal (after fmi2Fatal: only fmi2FreeInstance remains)";
    }
}

typedef struct {
    fmi2Component c;                  /* pythonfmu's component */
    char* name;
    char* resources;                  /* the resource folder as pythonfmu gives it to the slave */
    int resources_fd;                 /* an open folder behind resources = /proc/self/fd/N, or -1 */
    fmi2CallbackLogger logger;        /* the host's */
    fmi2ComponentEnvironment env;     /* the host's */
    fmi2CallbackFunctions for_pythonfmu; /* the host's callbacks with the front's logger */
    int debug_logging;
    size_t n_categories;
    char** categories;
    int state;                        /* one of the states above */
    int state_before_error;           /* where fmi2SetFMUstate returns to from the error state */
    int pythonfmu_released;           /* pythonfmu released its Python objects (its fmi2Fatal): not freed again */
    int stepped_once;                 /* the exit handler was registered after the first step */
    PyObject* refusals;               /* the list the slave appends refusal reasons to, or NULL */
    fmi2FMUstate* states;             /* the FMU states this instance handed out and not freed */
    size_t n_states, cap_states;
} Front;

static void anchor(void) {}

static void load_real(void)
{
    Dl_info info;
    if (!dladdr((void*)&anchor, &info) || !info.dli_fname) {
        snprintf(real.error, sizeof real.error, "triwheel front: cannot find its own file");
        return;
    }
    /* <id>_front.so (loaded by the FMU's loader, fmi2_loader.c) or <id>.so: <id>_pythonfmu.so beside it */
    size_t n = strlen(info.dli_fname), own = strlen(OWN_SUFFIX);
    if (n > own && strcmp(info.dli_fname + n - own, OWN_SUFFIX) == 0)
        n -= own;
    else if (n > 3 && strcmp(info.dli_fname + n - 3, ".so") == 0)
        n -= 3;
    else {
        snprintf(real.error, sizeof real.error, "triwheel front: unexpected file name %s", info.dli_fname);
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%.*s%s", (int)n, info.dli_fname, FRONT_SUFFIX);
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
    real.finalize = (void (*)(void))dlsym(lib, FINALIZE_SYMBOL);
}

/* The importer unloads the front: pythonfmu's library goes with it, as it went before the front. */
__attribute__((destructor)) static void unload_real(void)
{
    if (real.lib)
        dlclose(real.lib);
}

/* -- Python's end in a C host ---------------------------------------------------------------
 * Exit handlers run in reverse order of registration. pythonfmu finalizes Python from a static
 * destructor registered when its library was loaded, before any extension module; scipy's
 * C++ extensions register destructors when they load, and those then run first, so
 * Py_Finalize walks objects whose C++ state is gone. The front that saw its pythonfmu start
 * Python (the owner) finalizes it from an exit handler that every front registers again after
 * each call that may have loaded modules: the latest registration runs first. The owner pins
 * itself (a host's dlclose would unload the handler) and publishes the registration in
 * HANDOVER_MODULE for the fronts of other FMUs. In a Python host nothing of this happens:
 * Python was initialized before, pythonfmu does not own it, and the host finalizes it itself. */
static int finalized;

static void finalize_at_exit(void)
{
    if (finalized)
        return;
    finalized = 1;
    if (real.finalize)
        real.finalize();              /* pythonfmu's worker thread runs Py_Finalize */
}

static void register_exit_handler(void) { atexit(finalize_at_exit); }

static void (*registration)(void);   /* the owner's register_exit_handler, once known */
static int owner;                     /* this front's pythonfmu started Python */
static int live;                      /* this front's instances not yet freed */

/* Register the owner's exit handler again (GIL held if gil, for the first lookup). */
static void schedule_finalize(int gil)
{
    if (!registration && gil) {
        PyObject* module = PyImport_AddModule(HANDOVER_MODULE); /* borrowed */
        PyObject* capsule = module ? PyObject_GetAttrString(module, EXIT_HANDLER_ATTRIBUTE) : NULL;
        if (capsule && PyCapsule_IsValid(capsule, EXIT_HANDLER_CAPSULE))
            registration = (void (*)(void))PyCapsule_GetPointer(capsule, EXIT_HANDLER_CAPSULE);
        Py_XDECREF(capsule);
        PyErr_Clear();
    }
    if (registration)
        registration();
}

/* This front's pythonfmu has just started Python (GIL held): keep the front loaded, publish. */
static void become_owner(void)
{
    Dl_info info;
    if (dladdr((void*)&anchor, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    PyObject* module = PyImport_AddModule(HANDOVER_MODULE);
    PyObject* capsule = PyCapsule_New((void*)register_exit_handler, EXIT_HANDLER_CAPSULE, NULL);
    if (module && capsule)
        PyObject_SetAttrString(module, EXIT_HANDLER_ATTRIBUTE, capsule);
    Py_XDECREF(capsule);
    PyErr_Clear();
    registration = register_exit_handler;
    owner = 1;
}

/* -- thread states ------------------------------------------------------------------------
 * pythonfmu takes the GIL with PyGILState_Ensure on every call. In a host thread that has no
 * Python thread state (any thread of a C host: pythonfmu started Python in a thread of its
 * own), that creates a thread state and PyGILState_Release destroys it again: a few system
 * calls per FMI call. The front gives such a thread a thread state once and keeps it (the GIL
 * released): pythonfmu's Ensure then only takes the GIL. A Python host's threads have their own. */
static void keep_thread_state(void)
{
    if (!Py_IsInitialized() || PyGILState_GetThisThreadState() != NULL)
        return;
    PyGILState_Ensure();              /* a thread state for this thread, never released ... */
    PyEval_SaveThread();              /* ... but the GIL is (the state stays this thread's) */
}

/* The instance whose call into pythonfmu is under way in this thread: pythonfmu's messages are
 * passed to its host's logger (pythonfmu calls the logger within the call, in the same thread). */
static __thread void* calling;

static void enter(void* f)
{
    calling = f;
    keep_thread_state();
}

/* -- logging ------------------------------------------------------------------------------ */
static int category_passes(const Front* f, const char* category)
{
    if (!f->n_categories)
        return 1;
    for (size_t i = 0; i < f->n_categories; i++)
        if (strcmp(f->categories[i], category) == 0)
            return 1;
    return 0;
}

/* A message to the host: always the argument of "%s", whoever wrote it. */
static void say(Front* f, fmi2Status status, const char* category, const char* message)
{
    if (f->logger)
        f->logger(f->env, f->name, status, category ? category : "", "%s", message ? message : "");
}

/* The logger pythonfmu is given: its messages (which it passes as formats, with no arguments)
 * go to the host of the instance being called, as data, with the host's environment.
 * pythonfmu's own debug logging is always on (it drops every message when it is off, the reason
 * fmi2Instantiate failed among them): the front passes an error or fatal message always, any
 * other as the host chose (fmi2SetDebugLogging, the categories). */
static void pythonfmu_logger(fmi2ComponentEnvironment ignored, fmi2String instance, fmi2Status status,
                             fmi2String category, fmi2String message, ...)
{
    (void)ignored;
    (void)instance;
    Front* f = calling;
    if (!f)
        return;
    if (status >= fmi2Error || (f->debug_logging && category_passes(f, category ? category : "")))
        say(f, status, category, message);
}

/* The front's own error message: passed on whether debug logging is on or not (it explains the
 * fmi2Error returned); with debug logging on, only if its category is among the chosen ones. */
static void log_error(Front* f, const char* message)
{
    if (!f->debug_logging || category_passes(f, ERROR_CATEGORY))
        say(f, fmi2Error, ERROR_CATEGORY, message);
}

static void enter_error(Front* f)
{
    if (f->state != ERROR_STATE && f->state != FATAL_STATE) {
        f->state_before_error = f->state;
        f->state = ERROR_STATE;
    }
}

/* fmi2Error with a message (the instance enters the error state, as FMI 2.0 says). */
static fmi2Status refuse(Front* f, const char* message)
{
    log_error(f, message);
    enter_error(f);
    return fmi2Error;
}

/* 1 if function fn may be called in f's state (a mask of states), else 0 with fmi2Error logged. */
static int allowed(Front* f, int states, const char* fn)
{
    if (f->state & states)
        return 1;
    char text[320];
    snprintf(text, sizeof text, "%s is not allowed in the state %s (FMI 2.0 co-simulation)", fn,
             state_name(f->state));
    log_error(f, text);
    enter_error(f);
    return 0;
}

#define FRONT(c) ((Front*)(c))
/* The Front of component c in one of the states, or return fmi2Error from the calling function. */
#define ENTER(f, c, states, fn)                   \
    Front* f = FRONT(c);                          \
    if (!f || !allowed(f, (states), (fn)))       \
        return fmi2Error;

static int set_categories(Front* f, int on, size_t n, const fmi2String categories[])
{
    for (size_t i = 0; i < f->n_categories; i++)
        free(f->categories[i]);
    free(f->categories);
    f->categories = NULL;
    f->n_categories = 0;
    f->debug_logging = on;
    if (!n || !categories)
        return 1;
    char** copy = calloc(n, sizeof *copy);
    if (!copy)
        return 0;
    for (size_t i = 0; i < n; i++) {
        copy[i] = strdup(categories[i] ? categories[i] : "");
        if (!copy[i]) {
            for (size_t k = 0; k < i; k++)
                free(copy[k]);
            free(copy);
            return 0;
        }
    }
    f->categories = copy;
    f->n_categories = n;
    return 1;
}

/* -- refusals ----------------------------------------------------------------------------- */
/* After a call into the slave: fmi2Error with each reason logged if it refused. */
static fmi2Status take_refusals(Front* f, fmi2Status status)
{
    if (!f->refusals)
        return status;
    PyGILState_STATE g = PyGILState_Ensure();
    Py_ssize_t n = PyList_Size(f->refusals);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* reason = PyList_GetItem(f->refusals, i); /* borrowed */
        PyObject* bytes = reason ? PyUnicode_AsUTF8String(reason) : NULL;
        log_error(f, bytes ? PyBytes_AsString(bytes) : "the call was refused");
        Py_XDECREF(bytes);
    }
    if (n > 0)
        PyList_SetSlice(f->refusals, 0, n, NULL);
    PyErr_Clear();
    PyGILState_Release(g);
    if (n <= 0)
        return status;
    enter_error(f);
    return status > fmi2Error ? status : fmi2Error;
}

/* The status of a call forwarded to pythonfmu, with the state it leads to. */
static fmi2Status forwarded(Front* f, fmi2Status status)
{
    calling = NULL;
    status = take_refusals(f, status);
    if (status == fmi2Error) {
        enter_error(f);
    } else if (status == fmi2Fatal) {
        f->state = FATAL_STATE;
        f->pythonfmu_released = 1;    /* pythonfmu released its slave and would release it again */
    }
    return status;
}

/* Forward a call to pythonfmu: the instance known for its messages first, then the call. */
#define CALL(f, call) (enter(f), forwarded((f), (call)))

/* -- the GUID ----------------------------------------------------------------------------- */
/* 1 if guid is the GUID of the model description beside the resource folder (or there is no
 * model description to check against), else 0 with why set. */
static int guid_matches(const char* resources, const char* guid, char* why, size_t n_why)
{
    if (!guid || !*guid) {
        snprintf(why, n_why, "no GUID given to fmi2Instantiate (FMI 2.0: the modelDescription.xml's guid)");
        return 0;
    }
    size_t n = strlen(resources) + 32;
    char* file = malloc(n);
    if (!file) {
        snprintf(why, n_why, "out of memory");
        return 0;
    }
    snprintf(file, n, "%s/../modelDescription.xml", resources);
    FILE* fh = fopen(file, "rb");
    free(file);
    if (!fh)
        return 1;                     /* the host kept only the resources: nothing to compare */
    char* text = malloc(MODEL_DESCRIPTION_LIMIT + 1);
    size_t len = text ? fread(text, 1, MODEL_DESCRIPTION_LIMIT, fh) : 0;
    fclose(fh);
    if (!text) {
        snprintf(why, n_why, "out of memory");
        return 0;
    }
    text[len] = 0;
    const char* at = text;
    while ((at = strstr(at, "guid=\"")) && at > text && !strchr(" \t\r\n", at[-1]))
        at += 6;                      /* "guid=" inside another name: look on */
    int ok = 1;
    if (at) {
        at += 6;
        const char* end = strchr(at, '"');
        size_t k = end ? (size_t)(end - at) : 0;
        if (end && !(strlen(guid) == k && strncmp(guid, at, k) == 0)) {
            snprintf(why, n_why, "fmi2Instantiate was given the GUID %.80s, but this FMU's modelDescription.xml "
                     "has guid %.*s: the host read another FMU's model description", guid, (int)(k < 80 ? k : 80), at);
            ok = 0;
        }
    }
    free(text);
    return ok;
}

/* -- the handover ------------------------------------------------------------------------ */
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

/* Give the slave the glue registered last a refusal list (GIL held), if it is this instance's:
 * the same instance name and resource folder, and the glue's protocol. Otherwise refusals stay
 * off (the slave then keeps pythonfmu's behaviour). */
static void take_slave(Front* f)
{
    Py_CLEAR(f->refusals);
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
        f->refusals = PyList_New(0);
        if (f->refusals && PyObject_SetAttrString(slave, REFUSALS_ATTRIBUTE, f->refusals) != 0)
            Py_CLEAR(f->refusals);
    }
    Py_XDECREF(slave);
    PyErr_Clear();
}

/* -- FMU states --------------------------------------------------------------------------- */
static int known_state(const Front* f, fmi2FMUstate s, size_t* at)
{
    for (size_t i = 0; s && i < f->n_states; i++)
        if (f->states[i] == s) {
            if (at)
                *at = i;
            return 1;
        }
    return 0;
}

static int remember_state(Front* f, fmi2FMUstate s)
{
    if (!s || known_state(f, s, NULL))
        return 1;
    if (f->n_states == f->cap_states) {
        size_t cap = f->cap_states ? 2 * f->cap_states : 8;
        fmi2FMUstate* grown = realloc(f->states, cap * sizeof *grown);
        if (!grown)
            return 0;
        f->states = grown;
        f->cap_states = cap;
    }
    f->states[f->n_states++] = s;
    return 1;
}

static void forget_state(Front* f, size_t at)
{
    f->states[at] = f->states[--f->n_states];
}

/* 1 if s is a state this instance handed out, else 0 with fmi2Error logged. */
static int state_of(Front* f, fmi2FMUstate s, const char* fn)
{
    if (known_state(f, s, NULL))
        return 1;
    char text[200];
    snprintf(text, sizeof text, "%s: %p is not an FMU state of this instance (from fmi2GetFMUstate or "
             "fmi2DeSerializeFMUstate, not freed)", fn, (void*)s);
    log_error(f, text);
    enter_error(f);
    return 0;
}

/* -- the resource location ---------------------------------------------------------------- */
static int hex_value(char c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

/* The path of a file URI (RFC 8089: file:///p, file://localhost/p, file:/p), percent-decoded
 * (RFC 3986; a '%' not followed by two hex digits stays as it is), or a plain absolute path as
 * it is. decode=0 leaves the escapes (for hosts that do not encode). NULL with why set if invalid. */
static char* uri_path(const char* uri, int decode, char* why, size_t n_why)
{
    const char* p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            const char* slash = strchr(p, '/');
            size_t host = slash ? (size_t)(slash - p) : strlen(p);
            if (!slash || !(host == 0 || (host == 9 && strncmp(p, "localhost", 9) == 0))) {
                snprintf(why, n_why, "the resource location %s names another host or no path", uri);
                return NULL;
            }
            p = slash;
        }
    }
    if (*p != '/') {
        snprintf(why, n_why, "the resource location %s is not a file URI or an absolute path", uri);
        return NULL;
    }
    char* out = malloc(strlen(p) + 1);
    if (!out) {
        snprintf(why, n_why, "out of memory");
        return NULL;
    }
    char* o = out;
    while (*p) {
        int hi, lo;
        if (decode && p[0] == '%' && (hi = hex_value(p[1])) >= 0 && (lo = hex_value(p[2])) >= 0) {
            if (hi == 0 && lo == 0) {
                free(out);
                snprintf(why, n_why, "the resource location %s contains %%00", uri);
                return NULL;
            }
            *o++ = (char)(hi * 16 + lo);
            p += 3;
        } else {
            *o++ = *p++;
        }
    }
    *o = 0;
    return out;
}

static int is_folder_with_slave(const char* path)
{
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISDIR(st.st_mode))
        return 0;
    size_t n = strlen(path) + 32;
    char* file = malloc(n);
    if (!file)
        return 0;
    snprintf(file, n, "%s/slavemodule.txt", path);
    int ok = access(file, R_OK) == 0;
    free(file);
    return ok;
}

static int ascii(const char* s)
{
    for (; *s; s++)
        if ((unsigned char)*s >= 0x80)
            return 0;
    return 1;
}

/* The resource folder for pythonfmu, which turns "%20" into a space and drops "file://", and
 * whose Python, started by pythonfmu in a C host, decodes file names as ASCII (an embedded
 * interpreter in the C locale): the decoded path itself where it is ASCII and pythonfmu leaves it
 * unchanged, else /proc/self/fd/N of the folder opened here (kept open in f->resources_fd).
 * NULL with why set if there is no such folder, or the GUID is not the FMU's. */
static char* resource_folder(Front* f, const char* uri, const char* guid, char* why, size_t n_why)
{
    if (!uri || !*uri) {
        snprintf(why, n_why, "no resource location given (the FMU's Python code is in its resources folder)");
        return NULL;
    }
    char* path = uri_path(uri, 1, why, n_why);
    if (!path)
        return NULL;
    if (!is_folder_with_slave(path)) {
        char* raw = uri_path(uri, 0, why, n_why);      /* a host that did not percent-encode */
        if (raw && is_folder_with_slave(raw)) {
            free(path);
            path = raw;
        } else {
            free(raw);
            snprintf(why, n_why, "the resource folder %s (from %s) does not exist or has no slavemodule.txt",
                     path, uri);
            free(path);
            return NULL;
        }
    }
    if (!guid_matches(path, guid, why, n_why)) {
        free(path);
        return NULL;
    }
    if (ascii(path) && !strstr(path, "%20") && !strstr(path, "file://"))
        return path;
    f->resources_fd = open(path, O_PATH | O_DIRECTORY | O_CLOEXEC);
    if (f->resources_fd < 0) {
        snprintf(why, n_why, "the resource folder %s cannot be opened", path);
        free(path);
        return NULL;
    }
    free(path);
    char* proc = malloc(40);
    if (!proc) {
        snprintf(why, n_why, "out of memory");
        return NULL;
    }
    snprintf(proc, 40, "/proc/self/fd/%d", f->resources_fd);
    return proc;
}

/* -- the FMI functions ------------------------------------------------------------------- */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

static void free_front(Front* f)
{
    set_categories(f, 0, 0, NULL);
    if (f->resources_fd >= 0)
        close(f->resources_fd);
    free(f->states);
    free(f->name);
    free(f->resources);
    free(f);
}

/* fmi2Instantiate's failure before pythonfmu ran: said to the host's logger, as data. */
static void instantiate_failed(const fmi2CallbackFunctions* functions, const char* name, fmi2Status status,
                               const char* category, const char* message)
{
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, name, status, category, "%s", message);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char* name = instanceName ? instanceName : "";
    pthread_once(&real_once, load_real);
    if (real.error[0] || !real.Instantiate) {
        instantiate_failed(functions, name, fmi2Fatal, "logStatusFatal", real.error);
        return NULL;
    }
    Front* f = calloc(1, sizeof *f);
    char why[4400] = "out of memory";
    if (f) {
        f->resources_fd = -1;
        f->name = strdup(name);
        f->resources = f->name ? resource_folder(f, fmuResourceLocation, fmuGUID, why, sizeof why) : NULL;
    }
    if (!f || !f->name || !f->resources) {
        instantiate_failed(functions, name, fmi2Error, ERROR_CATEGORY, why);
        if (f)
            free_front(f);
        return NULL;
    }
    if (functions) {
        f->logger = functions->logger;
        f->env = functions->componentEnvironment;
        f->for_pythonfmu = *functions;
    }
    f->for_pythonfmu.logger = pythonfmu_logger;
    /* pythonfmu declares canNotUseMemoryManagementFunctions, so a host may pass NULL, but it
     * allocates through them all the same */
    if (!f->for_pythonfmu.allocateMemory || !f->for_pythonfmu.freeMemory) {
        f->for_pythonfmu.allocateMemory = calloc;
        f->for_pythonfmu.freeMemory = free;
    }
    f->debug_logging = loggingOn == fmi2True;
    f->state = INSTANTIATED;
    /* pythonfmu strips "file://" and turns "%20" into a space: the folder, as it will use it */
    size_t n = strlen(f->resources) + 8;
    char* location = malloc(n);
    if (!location) {
        instantiate_failed(functions, name, fmi2Error, ERROR_CATEGORY, "out of memory");
        free_front(f);
        return NULL;
    }
    snprintf(location, n, "file://%s", f->resources);
    int python_was_running = Py_IsInitialized();
    enter(f);
    fmi2Component c = real.Instantiate(instanceName, fmuType, fmuGUID, location, &f->for_pythonfmu, visible,
                                       fmi2True);   /* the front filters (pythonfmu_logger) */
    calling = NULL;
    free(location);
    if (!c) {
        say(f, fmi2Error, ERROR_CATEGORY, "fmi2Instantiate failed: pythonfmu could not make the slave "
            "(the messages before this one say why)");
        free_front(f);
        return NULL;
    }
    f->c = c;
    live++;
    keep_thread_state();
    PyGILState_STATE g = PyGILState_Ensure();
    if (!python_was_running && !registration)
        become_owner();
    take_slave(f);
    schedule_finalize(1);
    PyGILState_Release(g);
    return f;
}

void fmi2FreeInstance(fmi2Component c)
{
    Front* f = FRONT(c);
    if (!f)
        return;
    enter(f);
    PyGILState_STATE g = PyGILState_Ensure();
    Py_CLEAR(f->refusals);
    schedule_finalize(1);
    PyGILState_Release(g);
    if (!f->pythonfmu_released)
        real.FreeInstance(f->c);
    calling = NULL;
    free_front(f);
    /* Where pythonfmu did not start Python (a Python host, or another FMU's pythonfmu did), its
     * finalizePythonInterpreter only joins its worker thread, which ended at once, and drops its
     * static handle: done when the last instance goes, as a host that knows pythonfmu does. Left
     * to pythonfmu's library destructor at exit, that corrupted the heap in 3 of 8 runs of a
     * Python host. A later instantiate makes a new handle. */
    if (--live == 0 && !owner && real.finalize)
        real.finalize();
}

/* pythonfmu's extra export: the importer releases the interpreter handle before unloading */
__attribute__((visibility("default"))) void finalizePythonInterpreter(void)
{
    if (real.finalize)
        real.finalize();
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    ENTER(f, c, ANY_STATE, "fmi2SetDebugLogging")
    if (!set_categories(f, loggingOn == fmi2True, n, categories))
        return refuse(f, "fmi2SetDebugLogging: out of memory for the log categories");
    return CALL(f, real.SetDebugLogging(f->c, fmi2True, 0, NULL));   /* the front filters */
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop)
{
    ENTER(f, c, INSTANTIATED, "fmi2SetupExperiment")
    return CALL(f, real.SetupExperiment(f->c, tolDef, tol, start, stopDef, stop));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(f, c, INSTANTIATED, "fmi2EnterInitializationMode")
    fmi2Status s = CALL(f, real.EnterInitializationMode(f->c));
    if (s <= fmi2Warning)
        f->state = INITIALIZATION_MODE;
    return s;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(f, c, INITIALIZATION_MODE, "fmi2ExitInitializationMode")
    fmi2Status s = CALL(f, real.ExitInitializationMode(f->c));
    if (s <= fmi2Warning)
        f->state = STEP_COMPLETE;
    schedule_finalize(0);             /* the component is built now: its modules are loaded */
    return s;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER(f, c, STEP_COMPLETE | STEP_FAILED, "fmi2Terminate")
    fmi2Status s = CALL(f, real.Terminate(f->c));
    if (s <= fmi2Warning)
        f->state = TERMINATED;
    schedule_finalize(0);
    return s;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER(f, c, ANY_STATE, "fmi2Reset")
    fmi2Status s = CALL(f, real.Reset(f->c));     /* pythonfmu makes a new Python slave */
    if (s > fmi2Warning)
        return s;
    PyGILState_STATE g = PyGILState_Ensure();
    take_slave(f);
    PyGILState_Release(g);
    f->state = INSTANTIATED;
    return s;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER(f, c, STEP_COMPLETE, "fmi2DoStep")
    fmi2Status s = CALL(f, real.DoStep(f->c, t, h, noSetFMUStatePriorToCurrentPoint));
    if (s == fmi2Discard)
        f->state = STEP_FAILED;
    if (!f->stepped_once && s == fmi2OK) {
        f->stepped_once = 1;              /* the first step may have loaded modules */
        schedule_finalize(0);
    }
    return s;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER(f, c, ANY_STATE, "fmi2SetFMUstate")
    if (!state_of(f, state, "fmi2SetFMUstate"))
        return fmi2Error;
    int from_error = f->state == ERROR_STATE;
    fmi2Status s = CALL(f, real.SetFMUstate(f->c, state));
    if (s <= fmi2Warning && from_error)
        f->state = f->state_before_error;      /* FMI 2.0: a stored state restarts after fmi2Error */
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    ENTER(f, c, ANY_STATE, "fmi2GetFMUstate")
    if (!state)
        return refuse(f, "fmi2GetFMUstate: FMUstate is NULL (it must point to where the state goes)");
    size_t at;
    if (*state && known_state(f, *state, &at)) {
        /* FMI 2.0: a state given back is updated; pythonfmu makes a new one: the old one goes */
        fmi2Status s = CALL(f, real.FreeFMUstate(f->c, state));
        if (s > fmi2Warning)
            return s;
        forget_state(f, at);
    }
    *state = NULL;                        /* anything else the host left there is not a state */
    fmi2Status s = CALL(f, real.GetFMUstate(f->c, state));
    if (s <= fmi2Warning && !remember_state(f, *state))
        return refuse(f, "fmi2GetFMUstate: out of memory");
    return s;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    ENTER(f, c, ANY_STATE, "fmi2FreeFMUstate")
    if (!state)
        return refuse(f, "fmi2FreeFMUstate: FMUstate is NULL (it must point to the state to free)");
    if (known_state(f, (fmi2FMUstate)state, NULL))
        return refuse(f, "fmi2FreeFMUstate was given the state itself; FMI 2.0 passes its address "
                         "(fmi2FMUstate*), and sets the state to NULL");
    if (*state == NULL)
        return fmi2OK;                    /* FMI 2.0: freeing NULL does nothing */
    if (!state_of(f, *state, "fmi2FreeFMUstate"))
        return fmi2Error;
    size_t at = 0;
    known_state(f, *state, &at);
    fmi2Status s = CALL(f, real.FreeFMUstate(f->c, state));
    if (s <= fmi2Warning) {
        forget_state(f, at);
        *state = NULL;
    }
    return s;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* n)
{
    ENTER(f, c, ANY_STATE, "fmi2SerializedFMUstateSize")
    if (!state_of(f, state, "fmi2SerializedFMUstateSize"))
        return fmi2Error;
    return CALL(f, real.SerializedFMUstateSize(f->c, state, n));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte b[], size_t n)
{
    ENTER(f, c, ANY_STATE, "fmi2SerializeFMUstate")
    if (!state_of(f, state, "fmi2SerializeFMUstate"))
        return fmi2Error;
    return CALL(f, real.SerializeFMUstate(f->c, state, b, n));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* state)
{
    ENTER(f, c, ANY_STATE, "fmi2DeSerializeFMUstate")
    if (!state)
        return refuse(f, "fmi2DeSerializeFMUstate: FMUstate is NULL (it must point to where the state goes)");
    *state = NULL;
    fmi2Status s = CALL(f, real.DeSerializeFMUstate(f->c, b, n, state));
    if (s <= fmi2Warning && !remember_state(f, *state))
        return refuse(f, "fmi2DeSerializeFMUstate: out of memory");
    return s;
}

/* -- forwarded, in the states FMI 2.0 allows ---------------------------------------------- */
#define FORWARD(fn, states, call)                  \
    {                                              \
        ENTER(f, c, states, "fmi2" #fn)            \
        return CALL(f, real.fn call);              \
    }

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
FORWARD(SetReal, SETTABLE, (f->c, vr, n, v))
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
FORWARD(GetReal, READABLE, (f->c, vr, n, v))
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
FORWARD(GetInteger, READABLE, (f->c, vr, n, v))
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
FORWARD(GetBoolean, READABLE, (f->c, vr, n, v))
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
FORWARD(GetString, READABLE, (f->c, vr, n, v))
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
FORWARD(SetInteger, SETTABLE, (f->c, vr, n, v))
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
FORWARD(SetBoolean, SETTABLE, (f->c, vr, n, v))
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
FORWARD(SetString, SETTABLE, (f->c, vr, n, v))
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
FORWARD(GetDirectionalDerivative, READABLE, (f->c, u, nu, z, nz, du, dz))
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
FORWARD(SetRealInputDerivatives, SETTABLE, (f->c, vr, n, order, v))
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
FORWARD(GetRealOutputDerivatives, STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE, (f->c, vr, n, order, v))
fmi2Status fmi2CancelStep(fmi2Component c)
FORWARD(CancelStep, ANY_STATE, (f->c))
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* v)
FORWARD(GetStatus, ANY_STATE, (f->c, s, v))
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* v)
FORWARD(GetRealStatus, ANY_STATE, (f->c, s, v))
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* v)
FORWARD(GetIntegerStatus, ANY_STATE, (f->c, s, v))
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v)
FORWARD(GetBooleanStatus, ANY_STATE, (f->c, s, v))
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* v)
FORWARD(GetStringStatus, ANY_STATE, (f->c, s, v))
