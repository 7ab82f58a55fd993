/* A generic FMI 2.0 co-simulation importer in C: the non-Python host of the portability tests.
 *
 *   fmi_host [--generic] [--reverse-free] [--dlclose] [--log] FMU [FMU ...]
 *   FMU = BINARY GUID RESOURCE_URI STEP N_STEPS N_IN {VR VALUE} N_OUT {VR}
 *
 * Loads each BINARY (binaries/linux64/<id>.so of an extracted FMU) with dlopen(RTLD_NOW) and
 * instantiates it, all in one process; then, FMU after FMU, sets its N_IN real inputs once,
 * takes N_STEPS steps of STEP seconds, and prints its N_OUT real outputs, one per line (%.17g).
 * Then it terminates and frees every instance, in the order given or in reverse
 * (--reverse-free).
 *
 * By default, after each fmi2FreeInstance it calls pythonfmu's finalizePythonInterpreter when
 * the binary exports it, as triwheel's own master does. --generic behaves like a host that
 * knows nothing of pythonfmu (fmusim, the FMU Compliance Checker): it never calls it.
 * --dlclose closes each library after its instance is freed, before the process exits (as
 * fmusim does). --log instantiates with loggingOn (messages to stderr).
 *
 * --system TICKS BASE EVERY runs the FMUs coupled instead, as triwheel's master does with the
 * jacobi coupling: each FMU's N_IN pairs are its parameters (set after fmi2Instantiate); time is
 * t_k = k * BASE; an FMU whose STEP is n base steps communicates at every k with k % n == 0; at
 * the start every FMU, in the order given, is fed its connected inputs from outputs read just then
 * (in initialization mode); at each tick the outputs of the communicating FMUs are read first,
 * then each communicating FMU is given the values of the connections whose source communicates
 * too, then (after fmi2ExitInitializationMode before its first step) each steps. Every EVERY ticks
 * and at the last it prints a CSV row "t,outputs of FMU 0,outputs of FMU 1,..." (%.17g, each
 * FMU's N_OUT outputs as read at its last communication point). --connect I VR J VR (repeatable,
 * before --system) connects output VR of FMU I to input VR of FMU J.
 *
 * --bench N CALLS measures the cost of one FMI call from a host thread: after initialization, the
 * first FMU's fmi2GetReal of its N_OUT outputs, CALLS times in a row, timed with
 * CLOCK_MONOTONIC, N times in alternation in a fresh thread that never had a Python thread state
 * and in a fresh thread that holds one made by the host (PyGILState_Ensure + PyEval_SaveThread
 * from the Python in the process: the floor); it prints one line per round "bare_ns held_ns"
 * (nanoseconds per call).
 *
 * Exit 2: usage, 3: dlopen failed, 4: a missing function, 5: instantiation failed, 6: an FMI
 * call failed, 7: no Python in the process for --bench.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_VARS 64
#define MAX_CONNECTIONS 128

typedef struct {
    const char *binary, *guid, *uri;
    double step;
    long n_steps;
    int n_in, n_out;
    fmi2ValueReference in_vr[MAX_VARS], out_vr[MAX_VARS];
    fmi2Real in_val[MAX_VARS], out_val[MAX_VARS];
    void* lib;
    fmi2Component c;
    fmi2InstantiateTYPE* instantiate;
    fmi2SetupExperimentTYPE* setup;
    fmi2EnterInitializationModeTYPE* enter;
    fmi2ExitInitializationModeTYPE* exit_init;
    fmi2SetRealTYPE* set_real;
    fmi2GetRealTYPE* get_real;
    fmi2DoStepTYPE* do_step;
    fmi2TerminateTYPE* terminate;
    fmi2FreeInstanceTYPE* free_instance;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %s %d] ", instance ? instance : "", category ? category : "", (int)status);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

#define LOAD(field, name)                                                              \
    if (!(f->field = (void*)dlsym(f->lib, #name))) {                                   \
        fprintf(stderr, "fmi_host: %s not found in %s: %s\n", #name, f->binary, dlerror()); \
        return 4;                                                                      \
    }

#define CHECK(call)                                              \
    if ((call) > fmi2Warning) {                                  \
        fprintf(stderr, "fmi_host: %s failed\n", #call);         \
        return 6;                                                \
    }

static int parse(Fmu* f, int argc, char** argv, int* a)
{
    if (*a + 6 > argc)
        return 0;
    f->binary = argv[(*a)++];
    f->guid = argv[(*a)++];
    f->uri = argv[(*a)++];
    f->step = atof(argv[(*a)++]);
    f->n_steps = atol(argv[(*a)++]);
    f->n_in = atoi(argv[(*a)++]);
    if (f->n_in < 0 || f->n_in > MAX_VARS || *a + 2 * f->n_in + 1 > argc)
        return 0;
    for (int i = 0; i < f->n_in; ++i) {
        f->in_vr[i] = (fmi2ValueReference)atol(argv[(*a)++]);
        f->in_val[i] = atof(argv[(*a)++]);
    }
    f->n_out = atoi(argv[(*a)++]);
    if (f->n_out < 0 || f->n_out > MAX_VARS || *a + f->n_out > argc)
        return 0;
    for (int i = 0; i < f->n_out; ++i)
        f->out_vr[i] = (fmi2ValueReference)atol(argv[(*a)++]);
    return 1;
}

static int load(Fmu* f)
{
    f->lib = dlopen(f->binary, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "fmi_host: dlopen failed: %s\n", dlerror());
        return 3;
    }
    LOAD(instantiate, fmi2Instantiate)
    LOAD(setup, fmi2SetupExperiment)
    LOAD(enter, fmi2EnterInitializationMode)
    LOAD(exit_init, fmi2ExitInitializationMode)
    LOAD(set_real, fmi2SetReal)
    LOAD(get_real, fmi2GetReal)
    LOAD(do_step, fmi2DoStep)
    LOAD(terminate, fmi2Terminate)
    LOAD(free_instance, fmi2FreeInstance)
    return 0;
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* -- --system: the jacobi coupling -------------------------------------------------------------- */
typedef struct {
    int from, to;
    fmi2ValueReference out, in;
} Connection;

static Connection connections[MAX_CONNECTIONS];
static int n_connections;

/* FMU f's output vr as last read (its N_OUT outputs, then any connected output not among them). */
static fmi2ValueReference read_vr[MAX_FMUS][MAX_VARS];
static fmi2Real read_val[MAX_FMUS][MAX_VARS];
static int n_read[MAX_FMUS];

static int read_index(int f, fmi2ValueReference vr)
{
    for (int i = 0; i < n_read[f]; ++i)
        if (read_vr[f][i] == vr)
            return i;
    if (n_read[f] == MAX_VARS)
        return -1;
    read_vr[f][n_read[f]] = vr;
    return n_read[f]++;
}

static int read_outputs(Fmu* fmus, int f)
{
    CHECK(fmus[f].get_real(fmus[f].c, read_vr[f], (size_t)n_read[f], read_val[f]))
    return 0;
}

/* Feed FMU j the connections whose source communicates at tick k (every one when initial). */
static int feed(Fmu* fmus, int j, long k, const long* every_n, int initial)
{
    fmi2ValueReference vr[MAX_CONNECTIONS];
    fmi2Real val[MAX_CONNECTIONS];
    size_t n = 0;
    for (int c = 0; c < n_connections; ++c) {
        Connection* x = &connections[c];
        if (x->to != j || !(initial || k % every_n[x->from] == 0))
            continue;
        if (initial) {
            int rc = read_outputs(fmus, x->from);
            if (rc)
                return rc;
        }
        vr[n] = x->in;
        val[n++] = read_val[x->from][read_index(x->from, x->out)];
    }
    if (n)
        CHECK(fmus[j].set_real(fmus[j].c, vr, n, val))
    return 0;
}

static int run_system(Fmu* fmus, int n, long ticks, double base, long every)
{
    long every_n[MAX_FMUS];
    int in_init[MAX_FMUS];
    for (int f = 0; f < n; ++f) {
        every_n[f] = (long)(fmus[f].step / base + 0.5);
        in_init[f] = 1;
        if (every_n[f] < 1 || ticks % every_n[f]) {
            fprintf(stderr, "fmi_host: STEP %g of FMU %d is not a whole number of base steps dividing TICKS\n",
                    fmus[f].step, f);
            return 2;
        }
        for (int i = 0; i < fmus[f].n_out; ++i)
            read_index(f, fmus[f].out_vr[i]);
    }
    for (int c = 0; c < n_connections; ++c)
        if (read_index(connections[c].from, connections[c].out) < 0)
            return 2;
    for (int j = 0; j < n; ++j) {            /* the initial exchange, in the order given */
        int rc = feed(fmus, j, 0, every_n, 1);
        if (rc)
            return rc;
    }
    for (long k = 0; k <= ticks; ++k) {
        double t = 0.0 + k * base;
        for (int f = 0; f < n; ++f)
            if (k % every_n[f] == 0) {
                int rc = read_outputs(fmus, f);
                if (rc)
                    return rc;
            }
        if (k % every == 0 || k == ticks) {
            printf("%.17g", t);
            for (int f = 0; f < n; ++f)
                for (int i = 0; i < fmus[f].n_out; ++i)
                    printf(",%.17g", read_val[f][i]);
            putchar('\n');
        }
        if (k == ticks)
            break;
        for (int j = 0; j < n; ++j)
            if (k % every_n[j] == 0) {
                int rc = feed(fmus, j, k, every_n, 0);
                if (rc)
                    return rc;
            }
        for (int f = 0; f < n; ++f)
            if (k % every_n[f] == 0) {
                if (in_init[f]) {
                    CHECK(fmus[f].exit_init(fmus[f].c))
                    in_init[f] = 0;
                }
                CHECK(fmus[f].do_step(fmus[f].c, t, every_n[f] * base, fmi2True))
            }
    }
    fflush(stdout);
    for (int f = 0; f < n; ++f)
        CHECK(fmus[f].terminate(fmus[f].c))
    return 0;
}

/* -- --bench: the cost of one call from a host thread --------------------------------------------- */
typedef struct {
    Fmu* fmu;
    long calls;
    int hold;                       /* make and keep a thread state first (the floor) */
    double ns_per_call;
    int rc;
} Bench;

static void* bench_thread(void* arg)
{
    Bench* b = arg;
    if (b->hold) {
        int (*ensure)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        void* (*save)(void) = (void* (*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
        if (!ensure || !save) {
            b->rc = 7;
            return NULL;
        }
        ensure();
        save();                     /* the GIL released, the thread state kept by this thread */
    }
    fmi2Real v[MAX_VARS];
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long i = 0; i < b->calls; ++i)
        if (b->fmu->get_real(b->fmu->c, b->fmu->out_vr, (size_t)b->fmu->n_out, v) > fmi2Warning) {
            b->rc = 6;
            return NULL;
        }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    b->ns_per_call = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)b->calls;
    return NULL;
}

static int bench(Fmu* f, long rounds, long calls)
{
    for (long r = 0; r < rounds; ++r) {
        double ns[2];
        for (int hold = 0; hold < 2; ++hold) {
            Bench b = {f, calls, hold, 0.0, 0};
            pthread_t th;
            pthread_create(&th, NULL, bench_thread, &b);
            pthread_join(th, NULL);
            if (b.rc)
                return b.rc;
            ns[hold] = b.ns_per_call;
        }
        printf("%.1f %.1f\n", ns[0], ns[1]);
    }
    fflush(stdout);
    return 0;
}

static int run(Fmu* f)
{
    CHECK(f->set_real(f->c, f->in_vr, (size_t)f->n_in, f->in_val))
    for (long k = 0; k < f->n_steps; ++k) {
        CHECK(f->do_step(f->c, k * f->step, f->step, fmi2True))
    }
    CHECK(f->get_real(f->c, f->out_vr, (size_t)f->n_out, f->out_val))
    for (int i = 0; i < f->n_out; ++i)
        printf("%.17g\n", f->out_val[i]);
    fflush(stdout);
    CHECK(f->terminate(f->c))
    return 0;
}

int main(int argc, char** argv)
{
    int generic = 0, reverse_free = 0, close_libs = 0, logging = 0, a = 1, n = 0;
    long ticks = 0, every = 1, rounds = 0, calls = 0;
    double base = 0.0;
    for (; a < argc && strncmp(argv[a], "--", 2) == 0; ++a) {
        if (strcmp(argv[a], "--system") == 0 && a + 3 < argc) {
            ticks = atol(argv[++a]);
            base = atof(argv[++a]);
            every = atol(argv[++a]);
            if (ticks < 1 || !(base > 0) || every < 1)
                return 2;
        } else if (strcmp(argv[a], "--connect") == 0 && a + 4 < argc && n_connections < MAX_CONNECTIONS) {
            Connection* x = &connections[n_connections++];
            x->from = atoi(argv[++a]);
            x->out = (fmi2ValueReference)atol(argv[++a]);
            x->to = atoi(argv[++a]);
            x->in = (fmi2ValueReference)atol(argv[++a]);
        } else if (strcmp(argv[a], "--bench") == 0 && a + 2 < argc) {
            rounds = atol(argv[++a]);
            calls = atol(argv[++a]);
            if (rounds < 1 || calls < 1)
                return 2;
        } else if (strcmp(argv[a], "--generic") == 0)
            generic = 1;
        else if (strcmp(argv[a], "--reverse-free") == 0)
            reverse_free = 1;
        else if (strcmp(argv[a], "--dlclose") == 0)
            close_libs = 1;
        else if (strcmp(argv[a], "--log") == 0)
            logging = 1;
        else
            break;
    }
    static Fmu fmus[MAX_FMUS];
    while (a < argc && n < MAX_FMUS && parse(&fmus[n], argc, argv, &a))
        ++n;
    for (int c = 0; c < n_connections; ++c)
        if (connections[c].from < 0 || connections[c].from >= n || connections[c].to < 0 || connections[c].to >= n)
            n = 0;
    if (n == 0 || a != argc) {
        fprintf(stderr, "usage: fmi_host [--generic] [--reverse-free] [--dlclose] [--log] "
                        "{BINARY GUID RESOURCE_URI STEP N_STEPS N_IN {VR VALUE} N_OUT {VR}}...\n");
        return 2;
    }
    for (int i = 0; i < n; ++i) {
        Fmu* f = &fmus[i];
        int rc = load(f);
        if (rc)
            return rc;
        char name[32];
        snprintf(name, sizeof name, "host%d", i);
        f->c = f->instantiate(name, fmi2CoSimulation, f->guid, f->uri, &callbacks, fmi2False, logging ? fmi2True : fmi2False);
        if (!f->c) {
            fprintf(stderr, "fmi_host: fmi2Instantiate of %s failed\n", f->binary);
            return 5;
        }
        if (ticks)                                       /* the N_IN pairs are parameters */
            CHECK(f->set_real(f->c, f->in_vr, (size_t)f->n_in, f->in_val))
        CHECK(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(f->enter(f->c))
        if (!ticks)
            CHECK(f->exit_init(f->c))
    }
    if (rounds) {
        int rc = bench(&fmus[0], rounds, calls);
        if (rc)
            return rc;
    } else if (ticks) {
        int rc = run_system(fmus, n, ticks, base, every);
        if (rc)
            return rc;
    }
    for (int i = 0; i < n && !ticks; ++i) {
        int rc = run(&fmus[i]);
        if (rc)
            return rc;
    }
    for (int j = 0; j < n; ++j) {
        Fmu* f = &fmus[reverse_free ? n - 1 - j : j];
        f->free_instance(f->c);
        /* pythonfmu 0.7.0: release its interpreter state now (docs/fmus.md); a generic host does not */
        void (*finalize)(void) = generic ? NULL : (void (*)(void))dlsym(f->lib, "finalizePythonInterpreter");
        if (finalize)
            finalize();
        if (close_libs)
            dlclose(f->lib);
    }
    return 0;
}
