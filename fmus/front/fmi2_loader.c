/*
 * triwheel's FMI 2.0 loader: the library an importer loads from a triwheel FMU
 * (binaries/linux64/<id>.so). It holds no reference to any Python symbol, so it loads in every
 * process, and it makes Python available before the parts that need it are loaded:
 *
 *   <id>.so            this loader: finds Python, then loads the front and forwards every call
 *   <id>_front.so      triwheel's front (fmi2_front.c), which forwards to pythonfmu's library
 *   <id>_pythonfmu.so  pythonfmu's library (runs the Python slave)
 *   python/            a standalone FMU only: the interpreter it carries (lib/libpython3.X.so.1.0,
 *                      the standard library; the packages are in resources/python3.X)
 *
 * Python in the process already (a Python host, or libpython preloaded): nothing to load; a
 * standalone FMU then checks that it is the version it carries (otherwise fmi2Instantiate fails
 * and says why). No Python in the process (a C/C++ host): a standalone FMU loads the libpython it
 * carries with RTLD_GLOBAL (extension modules resolve against it) and points PYTHONHOME to its
 * python/ (PYTHONPATH unset, PYTHONNOUSERSITE=1) until Python has started; an ordinary FMU looks
 * for a libpython (LOADER_DOC: the order is in docs/fmus.md) and loads the first that fits.
 * Whatever fails is said at fmi2Instantiate, to the host's logger, as data ("%s"), logging on or
 * off. No format string here comes from outside.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"

/* set by the build (fmus/front.py) */
#ifndef BUILD_LIBPYTHON
#define BUILD_LIBPYTHON ""            /* the building Python's libpython, tried first */
#endif
#ifndef PYTHON_MINORS
#define PYTHON_MINORS {11, 12, 13}    /* the Python 3 versions the FMUs run on */
#endif
#define FRONT_SUFFIX "_front.so"
#define CARRIED "python"              /* a standalone FMU's interpreter, beside this file */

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
    void* lib;
    char error[6000];                 /* why the FMU cannot run here (empty: it can) */
    char python[600];                 /* which Python serves it, for the log */
} front;
static pthread_once_t front_once = PTHREAD_ONCE_INIT;

static void anchor(void) {}

static int is_file(const char* path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0;
}

static int is_dir(const char* path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* "3.11" of a Python version text "3.11.7 (main, ...)": minor, or -1 */
static int minor_of(const char* version)
{
    if (!version || strncmp(version, "3.", 2) != 0)
        return -1;
    return atoi(version + 2);
}

/* The length of "3.11.7" in a Python version text ("3.11.7 (main, ...)"), at most 20. */
static int version_length(const char* version)
{
    size_t n = strcspn(version, " ");
    return (int)(n < 20 ? n : 20);
}

/* The version of the Python running in the process, or NULL if none. */
static const char* running_python(void)
{
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized"))
        return NULL;
    const char* (*get_version)(void) = (const char* (*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
    return get_version ? get_version() : "3.? (unknown version)";
}

/* -- a standalone FMU's own interpreter ------------------------------------------------------ */
/* The carried libpython (dir/python/lib/libpython3.X.so.1.0) into path; its minor, or -1. */
static int carried_libpython(const char* dir, char* path, size_t n)
{
    char lib[PATH_MAX];
    snprintf(lib, sizeof lib, "%s/" CARRIED "/lib", dir);
    DIR* d = opendir(lib);
    if (!d)
        return -1;
    int minor = -1;
    struct dirent* e;
    while ((e = readdir(d)) != NULL) {
        if (strncmp(e->d_name, "libpython3.", 11) == 0 && strstr(e->d_name, ".so")) {
            minor = atoi(e->d_name + 11);
            snprintf(path, n, "%s/%s", lib, e->d_name);
            break;
        }
    }
    closedir(d);
    return minor;
}

/* The environment the carried interpreter starts with, restored when Python runs (restore_env). */
static struct {
    int set;
    char* home;
    char* path;
    char* nousersite;
} saved;

static char* saved_copy(const char* name)
{
    const char* v = getenv(name);
    return v ? strdup(v) : NULL;
}

/* PYTHONHOME for the Python about to start (carried: also PYTHONPATH unset, PYTHONNOUSERSITE=1).
 * Without it an embedded Python takes its prefix from the first python3 on PATH, which may be
 * another installation's (its standard library and packages with this libpython). */
static void point_to(const char* home, int carried)
{
    saved.home = saved_copy("PYTHONHOME");
    saved.path = saved_copy("PYTHONPATH");
    saved.nousersite = saved_copy("PYTHONNOUSERSITE");
    saved.set = 1;
    setenv("PYTHONHOME", home, 1);
    if (carried) {
        unsetenv("PYTHONPATH");
        setenv("PYTHONNOUSERSITE", "1", 1);
    }
}

static void put_back(const char* name, char* value)
{
    if (value)
        setenv(name, value, 1);
    else
        unsetenv(name);
    free(value);
}

/* After the first fmi2Instantiate: the host's environment as it was (Python read it at start). */
static void restore_env(void)
{
    if (!saved.set)
        return;
    saved.set = 0;
    put_back("PYTHONHOME", saved.home);
    put_back("PYTHONPATH", saved.path);
    put_back("PYTHONNOUSERSITE", saved.nousersite);
}

/* -- an ordinary FMU: a libpython installed on this machine ---------------------------------- */
/* 1 if numpy is in a site folder of the Python at prefix (minor 3.m). */
static int has_numpy(const char* prefix, int m)
{
    const char* forms[] = {"%s/lib/python3.%d/site-packages/numpy", "%s/local/lib/python3.%d/dist-packages/numpy",
                           "%s/lib/python3/dist-packages/numpy"};
    char path[PATH_MAX];
    for (size_t i = 0; i < sizeof forms / sizeof forms[0]; i++) {
        snprintf(path, sizeof path, forms[i], prefix, m);
        if (is_dir(path))
            return 1;
    }
    return 0;
}

typedef struct {
    char path[PATH_MAX];
    char prefix[PATH_MAX];
    int minor;
} Candidate;

#define MAX_CANDIDATES 64
static Candidate candidates[MAX_CANDIDATES];
static int n_candidates;

static void add_candidate(const char* path, const char* prefix, int minor)
{
    if (n_candidates >= MAX_CANDIDATES || !is_file(path))
        return;
    char real[PATH_MAX];
    if (!realpath(path, real))
        return;
    for (int i = 0; i < n_candidates; i++)
        if (strcmp(candidates[i].path, real) == 0)
            return;
    Candidate* c = &candidates[n_candidates++];
    snprintf(c->path, sizeof c->path, "%s", real);
    snprintf(c->prefix, sizeof c->prefix, "%s", prefix);
    c->minor = minor;
}

/* The libpython of the Python at prefix, version 3.m (prefix/lib, or the multiarch folder). */
static void add_prefix(const char* prefix, int m)
{
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/lib/libpython3.%d.so.1.0", prefix, m);
    add_candidate(path, prefix, m);
    snprintf(path, sizeof path, "%s/lib/x86_64-linux-gnu/libpython3.%d.so.1.0", prefix, m);
    add_candidate(path, prefix, m);
}

/* The prefix of a libpython's path (.../lib/libpython* or .../lib/<multiarch>/libpython*). */
static void prefix_of(const char* lib, char* out, size_t n)
{
    snprintf(out, n, "%s", lib);
    for (int up = 0; up < 3; up++) {
        char* slash = strrchr(out, '/');
        if (!slash || slash == out)
            break;
        *slash = 0;
        size_t k = strlen(out);
        if (k >= 4 && strcmp(out + k - 4, "/lib") == 0) {
            out[k - 4] = 0;
            return;
        }
    }
}

/* The minor version in a libpython's file name (libpython3.X.so...), or -1. */
static int minor_of_lib(const char* path)
{
    const char* name = strrchr(path, '/');
    name = name ? name + 1 : path;
    return strncmp(name, "libpython3.", 11) == 0 ? atoi(name + 11) : -1;
}

/* Every candidate, in the documented order. */
static void find_candidates(void)
{
    static const int minors[] = PYTHON_MINORS;
    const int n_minors = (int)(sizeof minors / sizeof minors[0]);
    char prefix[PATH_MAX];
    const char* chosen = getenv("TRIWHEEL_LIBPYTHON");       /* 1: the user's choice */
    if (chosen && *chosen) {
        prefix_of(chosen, prefix, sizeof prefix);
        add_candidate(chosen, prefix, minor_of_lib(chosen));
    }
    if (BUILD_LIBPYTHON[0]) {                                /* 2: the Python the FMU was built with */
        prefix_of(BUILD_LIBPYTHON, prefix, sizeof prefix);
        add_candidate(BUILD_LIBPYTHON, prefix, minor_of_lib(BUILD_LIBPYTHON));
    }
    const char* path = getenv("PATH");                       /* 3: python3.X on PATH, newest first */
    for (int i = n_minors - 1; path && i >= 0; i--) {
        char* copy = strdup(path);
        for (char* save = NULL, *dir = strtok_r(copy, ":", &save); dir; dir = strtok_r(NULL, ":", &save)) {
            char exe[PATH_MAX], real[PATH_MAX];
            snprintf(exe, sizeof exe, "%s/python3.%d", dir, minors[i]);
            if (!realpath(exe, real))
                continue;
            char* slash = strrchr(real, '/');                /* <prefix>/bin/python3.X */
            if (slash)
                *slash = 0;
            slash = strrchr(real, '/');
            if (slash)
                *slash = 0;
            add_prefix(real, minors[i]);
        }
        free(copy);
    }
    const char* prefixes[] = {"/usr/local", "/usr"};         /* 4: the system's, newest first */
    for (int i = n_minors - 1; i >= 0; i--)
        for (size_t p = 0; p < sizeof prefixes / sizeof prefixes[0]; p++)
            add_prefix(prefixes[p], minors[i]);
}

static int minor_supported(int m)
{
    static const int minors[] = PYTHON_MINORS;
    for (size_t i = 0; i < sizeof minors / sizeof minors[0]; i++)
        if (minors[i] == m)
            return 1;
    return 0;
}

/* Load an installed libpython: the first candidate with numpy beside it, else the first that
 * loads (the FMU then says at instantiate what its Python lacks). 0 on success. */
static int load_installed(void)
{
    find_candidates();
    size_t used = 0;
    used += (size_t)snprintf(front.error, sizeof front.error,
                             "no Python for this FMU in the process, and no libpython of Python 3.11-3.13 "
                             "found (set TRIWHEEL_LIBPYTHON to one, preload it as `triwheel host-env` prints, "
                             "or use a standalone FMU: triwheel build --standalone). Looked at:");
    const char* chosen = getenv("TRIWHEEL_LIBPYTHON");
    int only_first = chosen && *chosen;               /* the user's choice is final */
    char real[PATH_MAX];
    if (only_first && (!realpath(chosen, real) || n_candidates == 0 || strcmp(real, candidates[0].path) != 0)) {
        snprintf(front.error, sizeof front.error, "TRIWHEEL_LIBPYTHON=%s is not a file (it names the libpython "
                 "for the FMUs to load, e.g. /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0)", chosen);
        return -1;
    }
    for (int pass = only_first ? 1 : 0; pass < 2; pass++) {
        for (int i = 0; i < (only_first ? (n_candidates > 0) : n_candidates); i++) {
            Candidate* c = &candidates[i];
            if (c->minor >= 0 && !minor_supported(c->minor))
                continue;
            if (pass == 0 && !has_numpy(c->prefix, c->minor))
                continue;
            if (dlopen(c->path, RTLD_NOW | RTLD_GLOBAL)) {
                char stdlib[PATH_MAX + 32];
                snprintf(stdlib, sizeof stdlib, "%s/lib/python3.%d/os.py", c->prefix, c->minor);
                int home = c->minor >= 0 && !getenv("PYTHONHOME") && is_file(stdlib);
                if (home)
                    point_to(c->prefix, 0);
                snprintf(front.python, sizeof front.python, "%s (found by the FMU%s%s)", c->path,
                         home ? "; PYTHONHOME " : "", home ? c->prefix : "");
                front.error[0] = 0;
                return 0;
            }
            if (pass == 1 && used < sizeof front.error)
                used += (size_t)snprintf(front.error + used, sizeof front.error - used, " %s (%s);", c->path,
                                         dlerror());
        }
    }
    if (n_candidates == 0 && used < sizeof front.error)
        snprintf(front.error + used, sizeof front.error - used, " nothing (no TRIWHEEL_LIBPYTHON, no python3.X "
                 "on PATH with a shared libpython, none in /usr/local/lib or /usr/lib)");
    return -1;
}

/* -- loading the front ---------------------------------------------------------------------- */
static void load_front(void)
{
    Dl_info info;
    if (!dladdr((void*)&anchor, &info) || !info.dli_fname) {
        snprintf(front.error, sizeof front.error, "triwheel loader: cannot find its own file");
        return;
    }
    char self[PATH_MAX], dir[PATH_MAX];
    snprintf(self, sizeof self, "%s", info.dli_fname);
    size_t n = strlen(self);
    if (n < 3 || strcmp(self + n - 3, ".so") != 0) {
        snprintf(front.error, sizeof front.error, "triwheel loader: unexpected file name %s", self);
        return;
    }
    snprintf(dir, sizeof dir, "%s", self);
    char* slash = strrchr(dir, '/');
    if (slash)
        *slash = 0;
    else
        snprintf(dir, sizeof dir, ".");
    char carried[PATH_MAX];
    int carried_minor = carried_libpython(dir, carried, sizeof carried);
    const char* running = running_python();
    if (running) {
        if (carried_minor >= 0 && minor_of(running) != carried_minor) {
            snprintf(front.error, sizeof front.error, "this standalone FMU carries Python 3.%d and its packages, "
                     "but the host process runs Python %.*s, and two versions cannot share a process: run it "
                     "in a host of Python 3.%d, or in a C/C++ host (which then loads the carried one), or use "
                     "the ordinary FMU, which runs in the host's Python", carried_minor, version_length(running),
                     running, carried_minor);
            return;
        }
        static const int minors[] = PYTHON_MINORS;
        if (carried_minor < 0 && minor_of(running) < minors[0]) {
            snprintf(front.error, sizeof front.error, "this FMU runs in Python 3.%d or newer (with numpy and "
                     "scipy), but the host process runs Python %.*s: use a host of a newer Python, or a "
                     "standalone FMU (triwheel build --standalone) in a C/C++ host", minors[0],
                     version_length(running), running);
            return;
        }
        snprintf(front.python, sizeof front.python, "the host's Python %.*s", version_length(running), running);
    } else if (carried_minor >= 0) {
        if (!dlopen(carried, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(front.error, sizeof front.error, "triwheel loader: cannot load the carried %s: %s", carried,
                     dlerror());
            return;
        }
        char home[PATH_MAX];
        snprintf(home, sizeof home, "%s/" CARRIED, dir);
        point_to(home, 1);
        snprintf(front.python, sizeof front.python, "the carried Python 3.%d (%s)", carried_minor, home);
    } else if (load_installed() != 0) {
        return;
    }
    char path[PATH_MAX + 16];
    snprintf(path, sizeof path, "%.*s%s", (int)(n - 3), self, FRONT_SUFFIX);
    void* lib = front.lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(front.error, sizeof front.error, "triwheel loader: cannot load %s with %s: %s", path, front.python,
                 dlerror());
        return;
    }
#define X(name) \
    if (!(front.name = (fmi2##name##TYPE*)dlsym(lib, "fmi2" #name))) { \
        snprintf(front.error, sizeof front.error, "triwheel loader: %s has no fmi2" #name, path); \
        return; \
    }
    FMI2_FUNCTIONS(X)
#undef X
    front.finalize = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
}

/* The importer unloads the FMU: the front goes with it (unless it pinned itself). */
__attribute__((destructor)) static void unload_front(void)
{
    if (front.lib)
        dlclose(front.lib);
}

/* -- the FMI functions ---------------------------------------------------------------------- */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pthread_once(&front_once, load_front);
    if (front.error[0]) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Fatal,
                              "logStatusFatal", "%s", front.error);
        return NULL;
    }
    if (loggingOn == fmi2True && functions && functions->logger)
        functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2OK, "logAll",
                          "%s", front.python);
    fmi2Component c = front.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                                        loggingOn);
    restore_env();                    /* Python has started (or failed to): it read its environment */
    return c;
}

/* pythonfmu's extra export, forwarded (an importer that knows pythonfmu calls it before unloading) */
__attribute__((visibility("default"))) void finalizePythonInterpreter(void)
{
    if (front.finalize)
        front.finalize();
}

/* Every other call goes to the front (an instance exists only if the front was loaded). */
#define FORWARD(fn, params, args) \
    fmi2Status fmi2##fn params { return front.fn args; }

void fmi2FreeInstance(fmi2Component c)
{
    if (c && front.FreeInstance)
        front.FreeInstance(c);
}

FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real d, fmi2Boolean e, fmi2Real g),
        (c, a, b, d, e, g))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t* n), (c, s, n))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n))
FORWARD(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s), (c, b, n, s))
FORWARD(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                   const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]),
        (c, u, nu, z, nz, du, dz))
FORWARD(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                  const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v))
FORWARD(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v))
FORWARD(DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no), (c, t, h, no))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status* v), (c, s, v))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real* v), (c, s, v))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer* v), (c, s, v))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean* v), (c, s, v))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String* v), (c, s, v))
