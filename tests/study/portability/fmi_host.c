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
 * fmusim does). --log instantiates with loggingOn (messages to stderr). Exit 2: usage, 3: dlopen failed, 4: a missing function, 5: instantiation
 * failed, 6: an FMI call failed.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_VARS 64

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
    for (; a < argc && strncmp(argv[a], "--", 2) == 0; ++a) {
        if (strcmp(argv[a], "--generic") == 0)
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
        CHECK(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(f->enter(f->c))
        CHECK(f->exit_init(f->c))
    }
    for (int i = 0; i < n; ++i) {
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
