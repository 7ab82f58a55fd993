/* A generic FMI 2.0 co-simulation importer in C: the non-Python host of the portability tests.
 *
 *   fmi_host BINARY GUID RESOURCE_URI STEP N_STEPS N_IN {VR VALUE} N_OUT {VR}
 *
 * Loads BINARY (binaries/linux64/<id>.so of an extracted FMU) with dlopen(RTLD_NOW),
 * instantiates it, sets the N_IN real inputs once, takes N_STEPS steps of STEP seconds
 * and prints the N_OUT real outputs, one per line (%.17g). After fmi2FreeInstance it calls
 * pythonfmu's finalizePythonInterpreter when the binary exports it. Exit 3: dlopen failed,
 * 4: a missing function, 5: instantiation failed, 6: an FMI call failed.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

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

#define LOAD(type, name)                                                    \
    type name = (type)dlsym(lib, #name);                                   \
    if (!name) {                                                            \
        fprintf(stderr, "fmi_host: %s not found: %s\n", #name, dlerror()); \
        return 4;                                                           \
    }

#define CHECK(call)                                              \
    if ((call) > fmi2Warning) {                                  \
        fprintf(stderr, "fmi_host: %s failed\n", #call);         \
        return 6;                                                \
    }

int main(int argc, char** argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: fmi_host BINARY GUID RESOURCE_URI STEP N_STEPS N_IN {VR VALUE} N_OUT {VR}\n");
        return 2;
    }
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi_host: dlopen failed: %s\n", dlerror());
        return 3;
    }
    LOAD(fmi2InstantiateTYPE*, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE*, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE*, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE*, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE*, fmi2SetReal)
    LOAD(fmi2GetRealTYPE*, fmi2GetReal)
    LOAD(fmi2DoStepTYPE*, fmi2DoStep)
    LOAD(fmi2TerminateTYPE*, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE*, fmi2FreeInstance)

    const double step = atof(argv[4]);
    const long n_steps = atol(argv[5]);
    int a = 6;
    const int n_in = atoi(argv[a++]);
    fmi2ValueReference in_vr[64];
    fmi2Real in_val[64];
    for (int i = 0; i < n_in && i < 64; ++i) {
        in_vr[i] = (fmi2ValueReference)atol(argv[a++]);
        in_val[i] = atof(argv[a++]);
    }
    const int n_out = atoi(argv[a++]);
    fmi2ValueReference out_vr[64];
    fmi2Real out_val[64];
    for (int i = 0; i < n_out && i < 64; ++i) out_vr[i] = (fmi2ValueReference)atol(argv[a++]);

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi_host: fmi2Instantiate failed\n");
        return 5;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    CHECK(fmi2SetReal(c, in_vr, (size_t)n_in, in_val))
    for (long k = 0; k < n_steps; ++k) {
        CHECK(fmi2DoStep(c, k * step, step, fmi2True))
    }
    CHECK(fmi2GetReal(c, out_vr, (size_t)n_out, out_val))
    for (int i = 0; i < n_out; ++i) printf("%.17g\n", out_val[i]);
    fflush(stdout);
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    /* pythonfmu 0.7.0 only: release its interpreter state now; otherwise a library destructor
       can write into freed memory at process exit (docs/fmus.md). Other FMUs lack the symbol. */
    void (*finalize)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    if (finalize) finalize();
    return 0;
}
