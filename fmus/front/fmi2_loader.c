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
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <sys/wait.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "fmi2_table.h"
#include "fmi2_remote.h"

/* set by the build (fmus/front.py) */
#ifndef BUILD_LIBPYTHON
#define BUILD_LIBPYTHON ""            /* the building Python's libpython, tried first */
#endif
#ifndef PYTHON_MINORS
#define PYTHON_MINORS {11, 12, 13}    /* the Python 3 versions the FMUs run on */
#endif
#define FRONT_SUFFIX "_front.so"
#define CARRIED "python"              /* a standalone FMU's interpreter, beside this file */
#define SERVER "fmi2_server"          /* a standalone FMU's server (fmi2_server.c), beside this file */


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

/* -- out of process: a standalone FMU in a host of another Python --------------------------- */
/* Each instance runs in a server process of its own (fmi2_server.c) with the interpreter the FMU
 * carries; every call is a round trip over a socket (fmi2_remote.h), the FMU's messages come back
 * during the call and go to the host's logger as data. */
static char loader_path[PATH_MAX], server_path[PATH_MAX + 16];
extern char** environ;

typedef struct {
    int fd;
    pid_t pid;
    int dead;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[256];
    Buf out, in;
    char* strings;                    /* fmi2GetString's answers, valid until the next call */
    uint64_t states[64];              /* the FMU states handed out (server-side pointers) */
    int n_states;
} Remote;

static void remote_say(Remote* r, fmi2Status status, const char* category, const char* message)
{
    if (r->logger)
        r->logger(r->env, r->name, status, category, "%s", message);
}

/* Send the request in r->out as function fn; pass on log frames; the result's status (r->in is
 * then after it), or fmi2Fatal when the server is gone. */
static fmi2Status rcall(Remote* r, int32_t fn)
{
    if (r->dead)
        return fmi2Fatal;
    if (send_frame(r->fd, fn, &r->out) == 0) {
        for (;;) {
            int32_t kind;
            if (recv_frame(r->fd, &kind, &r->in))
                break;
            if (kind == FRAME_RESULT) {
                int32_t status = get_i32(&r->in);
                buf_reset(&r->out);
                return r->in.bad ? fmi2Fatal : (fmi2Status)status;
            }
            int32_t status = get_i32(&r->in);
            const char* category = get_str(&r->in);
            const char* message = get_str(&r->in);
            remote_say(r, (fmi2Status)status, category, message);
        }
    }
    r->dead = 1;
    remote_say(r, fmi2Fatal, "logStatusFatal", "the FMU's server process (out of process: the host runs another "
               "Python) ended or cannot be reached");
    buf_reset(&r->out);
    return fmi2Fatal;
}

static void remote_end(Remote* r)
{
    if (r->fd >= 0)
        close(r->fd);
    if (r->pid > 0)
        waitpid(r->pid, NULL, 0);
    free(r->out.data);
    free(r->in.data);
    free(r->strings);
    free(r);
}

/* The host's environment for the server, less what would give it the host's Python. */
static char** server_environment(void)
{
    size_t n = 0;
    while (environ && environ[n])
        n++;
    char** env = calloc(n + 1, sizeof *env);
    size_t k = 0;
    for (size_t i = 0; env && i < n; i++)
        if (strncmp(environ[i], "LD_PRELOAD=", 11) && strncmp(environ[i], "PYTHONHOME=", 11) &&
            strncmp(environ[i], "PYTHONPATH=", 11))
            env[k++] = environ[i];
    return env;
}

static fmi2Component remote_instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String uri,
                                        const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                                        fmi2Boolean logging)
{
    Remote* r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    r->fd = -1;
    if (functions) {
        r->logger = functions->logger;
        r->env = functions->componentEnvironment;
    }
    snprintf(r->name, sizeof r->name, "%s", name ? name : "");
    if (access(server_path, X_OK) != 0)
        chmod(server_path, 0755);     /* an FMU extracted by a tool that drops the permissions */
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
        remote_say(r, fmi2Fatal, "logStatusFatal", "cannot make a socket for the FMU's server process");
        remote_end(r);
        return NULL;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, sv[1], REMOTE_FD);
    char* argv[] = {server_path, loader_path, NULL};
    char** env = server_environment();
    int rc = env ? posix_spawn(&r->pid, server_path, &actions, NULL, argv, env) : -1;
    posix_spawn_file_actions_destroy(&actions);
    free(env);
    close(sv[1]);
    r->fd = sv[0];
    if (rc != 0) {
        char text[PATH_MAX + 100];
        snprintf(text, sizeof text, "cannot start the FMU's server process %s (%s)", server_path, strerror(rc));
        remote_say(r, fmi2Fatal, "logStatusFatal", text);
        r->pid = 0;
        remote_end(r);
        return NULL;
    }
    put_str(&r->out, name);
    put_str(&r->out, guid);
    put_str(&r->out, uri);
    put_i32(&r->out, type);
    put_i32(&r->out, visible);
    put_i32(&r->out, logging);
    if (rcall(r, R_INSTANTIATE) > fmi2Warning) {
        remote_end(r);
        return NULL;
    }
    return r;
}

#define R(c) ((Remote*)(c))

static void remote_free_instance(fmi2Component c)
{
    rcall(R(c), R_FREE_INSTANCE);
    remote_end(R(c));
}

static fmi2Status remote_set_debug_logging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    put_i32(&R(c)->out, on);
    put_u64(&R(c)->out, cat ? n : 0);
    for (size_t i = 0; cat && i < n; i++)
        put_str(&R(c)->out, cat[i]);
    return rcall(R(c), R_SET_DEBUG_LOGGING);
}

static fmi2Status remote_setup(fmi2Component c, fmi2Boolean tol_def, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_def, fmi2Real stop)
{
    put_i32(&R(c)->out, tol_def);
    put_f64(&R(c)->out, tol);
    put_f64(&R(c)->out, start);
    put_i32(&R(c)->out, stop_def);
    put_f64(&R(c)->out, stop);
    return rcall(R(c), R_SETUP_EXPERIMENT);
}

#define REMOTE_PLAIN(fn, id) \
    static fmi2Status fn(fmi2Component c) { return rcall(R(c), id); }
REMOTE_PLAIN(remote_enter, R_ENTER_INIT)
REMOTE_PLAIN(remote_exit, R_EXIT_INIT)
REMOTE_PLAIN(remote_terminate, R_TERMINATE)
REMOTE_PLAIN(remote_reset, R_RESET)
REMOTE_PLAIN(remote_cancel, R_CANCEL_STEP)

static fmi2Status remote_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set)
{
    put_f64(&R(c)->out, t);
    put_f64(&R(c)->out, h);
    put_i32(&R(c)->out, no_set);
    return rcall(R(c), R_DO_STEP);
}

/* get/set of n values of one size: the value references, then (set) the values; (get) the answer */
static fmi2Status remote_values(fmi2Component c, int32_t fn, const fmi2ValueReference vr[], size_t n, void* values,
                                size_t size)
{
    Remote* r = R(c);
    put_u64(&r->out, n);
    buf_put(&r->out, vr, n * sizeof *vr);
    if (fn >= R_SET_REAL && fn != R_SET_STRING)
        buf_put(&r->out, values, n * size);
    if (fn == R_SET_STRING)
        for (size_t i = 0; i < n; i++)
            put_str(&r->out, ((const fmi2String*)values)[i]);
    fmi2Status s = rcall(r, fn);
    if (fn < R_SET_REAL && s <= fmi2Warning) {
        if (fn == R_GET_STRING) {
            free(r->strings);
            size_t left = r->in.len - r->in.at;
            r->strings = malloc(left ? left : 1);
            if (!r->strings)
                return fmi2Error;
            memcpy(r->strings, r->in.data + r->in.at, left);
            const char* at = r->strings;
            for (size_t i = 0; i < n; i++) {
                ((fmi2String*)values)[i] = at;
                at += strlen(at) + 1;
            }
        } else {
            const void* p = buf_get(&r->in, n * size);
            if (!p)
                return fmi2Error;
            memcpy(values, p, n * size);
        }
    }
    return s;
}

#define REMOTE_VALUES(fn, id, T, CONST) \
    static fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t n, CONST T v[]) \
    { return remote_values(c, id, vr, n, (void*)v, sizeof(T)); }
REMOTE_VALUES(remote_get_real, R_GET_REAL, fmi2Real, )
REMOTE_VALUES(remote_get_integer, R_GET_INTEGER, fmi2Integer, )
REMOTE_VALUES(remote_get_boolean, R_GET_BOOLEAN, fmi2Boolean, )
REMOTE_VALUES(remote_get_string, R_GET_STRING, fmi2String, )
REMOTE_VALUES(remote_set_real, R_SET_REAL, fmi2Real, const)
REMOTE_VALUES(remote_set_integer, R_SET_INTEGER, fmi2Integer, const)
REMOTE_VALUES(remote_set_boolean, R_SET_BOOLEAN, fmi2Boolean, const)
REMOTE_VALUES(remote_set_string, R_SET_STRING, fmi2String, const)

#define REMOTE_STATUS(fn, id, T, GET) \
    static fmi2Status fn(fmi2Component c, const fmi2StatusKind kind, T* v) \
    { \
        put_i32(&R(c)->out, kind); \
        fmi2Status s = rcall(R(c), id); \
        if (s <= fmi2Warning) \
            *v = (T)GET(&R(c)->in); \
        return s; \
    }
REMOTE_STATUS(remote_get_status, R_GET_STATUS, fmi2Status, get_i32)
REMOTE_STATUS(remote_get_real_status, R_GET_REAL_STATUS, fmi2Real, get_f64)
REMOTE_STATUS(remote_get_integer_status, R_GET_INTEGER_STATUS, fmi2Integer, get_i32)
REMOTE_STATUS(remote_get_boolean_status, R_GET_BOOLEAN_STATUS, fmi2Boolean, get_i32)

static fmi2Status remote_get_string_status(fmi2Component c, const fmi2StatusKind kind, fmi2String* v)
{
    (void)kind;
    *v = "";
    remote_say(R(c), fmi2Error, "logStatusError", "fmi2GetStringStatus: no string status (FMI 2.0: only "
               "fmi2PendingStatus, which this FMU never is)");
    return fmi2Discard;
}

/* FMU states: the server's pointers, known to this side so that a state given where its address
 * belongs is refused rather than read (the server's front checks everything else) */
static int remote_state_at(Remote* r, uint64_t s)
{
    for (int i = 0; s && i < r->n_states; i++)
        if (r->states[i] == s)
            return i;
    return -1;
}

static void remote_keep_state(Remote* r, uint64_t s)
{
    if (s && remote_state_at(r, s) < 0 && r->n_states < (int)(sizeof r->states / sizeof r->states[0]))
        r->states[r->n_states++] = s;
}

static void remote_drop_state(Remote* r, uint64_t s)
{
    int i = remote_state_at(r, s);
    if (i >= 0)
        r->states[i] = r->states[--r->n_states];
}

static fmi2Status remote_get_state(fmi2Component c, fmi2FMUstate* state)
{
    if (!state)
        return fmi2Error;
    uint64_t before = (uint64_t)(uintptr_t)*state;
    put_u64(&R(c)->out, remote_state_at(R(c), before) >= 0 ? before : 0);
    fmi2Status s = rcall(R(c), R_GET_STATE);
    if (s <= fmi2Warning) {
        uint64_t token = get_u64(&R(c)->in);
        if (token != before)
            remote_drop_state(R(c), before);
        remote_keep_state(R(c), token);
        *state = (fmi2FMUstate)(uintptr_t)token;
    }
    return s;
}

static fmi2Status remote_set_state(fmi2Component c, fmi2FMUstate state)
{
    put_u64(&R(c)->out, (uint64_t)(uintptr_t)state);
    return rcall(R(c), R_SET_STATE);
}

static fmi2Status remote_free_state(fmi2Component c, fmi2FMUstate* state)
{
    if (!state || remote_state_at(R(c), (uint64_t)(uintptr_t)state) >= 0) {
        remote_say(R(c), fmi2Error, "logStatusError", "fmi2FreeFMUstate needs the address of a state (FMI 2.0: "
                   "fmi2FMUstate*), and was given NULL or the state itself");
        return fmi2Error;
    }
    uint64_t token = (uint64_t)(uintptr_t)*state;
    put_u64(&R(c)->out, token);
    fmi2Status s = rcall(R(c), R_FREE_STATE);
    if (s <= fmi2Warning) {
        remote_drop_state(R(c), token);
        *state = NULL;
    }
    return s;
}

static fmi2Status remote_state_size(fmi2Component c, fmi2FMUstate state, size_t* n)
{
    put_u64(&R(c)->out, (uint64_t)(uintptr_t)state);
    fmi2Status s = rcall(R(c), R_STATE_SIZE);
    if (s <= fmi2Warning)
        *n = (size_t)get_u64(&R(c)->in);
    return s;
}

static fmi2Status remote_serialize(fmi2Component c, fmi2FMUstate state, fmi2Byte b[], size_t n)
{
    put_u64(&R(c)->out, (uint64_t)(uintptr_t)state);
    put_u64(&R(c)->out, n);
    fmi2Status s = rcall(R(c), R_SERIALIZE_STATE);
    if (s <= fmi2Warning) {
        const void* p = buf_get(&R(c)->in, n);
        if (!p)
            return fmi2Error;
        memcpy(b, p, n);
    }
    return s;
}

static fmi2Status remote_deserialize(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* state)
{
    if (!state)
        return fmi2Error;
    put_u64(&R(c)->out, n);
    buf_put(&R(c)->out, b, n);
    fmi2Status s = rcall(R(c), R_DESERIALIZE_STATE);
    if (s <= fmi2Warning) {
        *state = (fmi2FMUstate)(uintptr_t)get_u64(&R(c)->in);
        remote_keep_state(R(c), (uint64_t)(uintptr_t)*state);
    }
    return s;
}

static fmi2Status remote_not_here(fmi2Component c, const char* fn)
{
    char text[200];
    snprintf(text, sizeof text, "%s: not available out of process (the FMU does not declare it)", fn);
    remote_say(R(c), fmi2Error, "logStatusError", text);
    return fmi2Error;
}

static fmi2Status remote_directional(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                     const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{
    (void)u, (void)nu, (void)z, (void)nz, (void)du, (void)dz;
    return remote_not_here(c, "fmi2GetDirectionalDerivative");
}

static fmi2Status remote_input_derivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                           const fmi2Integer order[], const fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    return remote_not_here(c, "fmi2SetRealInputDerivatives");
}

static fmi2Status remote_output_derivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                            const fmi2Integer order[], fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    return remote_not_here(c, "fmi2GetRealOutputDerivatives");
}

/* Every call of this FMU goes out of process (the server beside this file). */
static void go_remote(const char* self, const char* dir, int carried_minor, const char* running)
{
    snprintf(loader_path, sizeof loader_path, "%s", self);
    snprintf(server_path, sizeof server_path, "%s/" SERVER, dir);
    front.SetDebugLogging = remote_set_debug_logging;
    front.Instantiate = remote_instantiate;
    front.FreeInstance = remote_free_instance;
    front.SetupExperiment = remote_setup;
    front.EnterInitializationMode = remote_enter;
    front.ExitInitializationMode = remote_exit;
    front.Terminate = remote_terminate;
    front.Reset = remote_reset;
    front.GetReal = remote_get_real;
    front.GetInteger = remote_get_integer;
    front.GetBoolean = remote_get_boolean;
    front.GetString = remote_get_string;
    front.SetReal = remote_set_real;
    front.SetInteger = remote_set_integer;
    front.SetBoolean = remote_set_boolean;
    front.SetString = remote_set_string;
    front.GetFMUstate = remote_get_state;
    front.SetFMUstate = remote_set_state;
    front.FreeFMUstate = remote_free_state;
    front.SerializedFMUstateSize = remote_state_size;
    front.SerializeFMUstate = remote_serialize;
    front.DeSerializeFMUstate = remote_deserialize;
    front.GetDirectionalDerivative = remote_directional;
    front.SetRealInputDerivatives = remote_input_derivatives;
    front.GetRealOutputDerivatives = remote_output_derivatives;
    front.DoStep = remote_do_step;
    front.CancelStep = remote_cancel;
    front.GetStatus = remote_get_status;
    front.GetRealStatus = remote_get_real_status;
    front.GetIntegerStatus = remote_get_integer_status;
    front.GetBooleanStatus = remote_get_boolean_status;
    front.GetStringStatus = remote_get_string_status;
    snprintf(front.python, sizeof front.python, "the carried Python 3.%d in a process of its own (the host runs "
             "Python %.*s)", carried_minor, version_length(running), running);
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
            char server[PATH_MAX + 16];
            snprintf(server, sizeof server, "%s/" SERVER, dir);
            if (is_file(server)) {
                go_remote(self, dir, carried_minor, running);
                return;
            }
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
