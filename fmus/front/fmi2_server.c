/*
 * A standalone FMU's server: runs one instance of the FMU in a process of its own, for a host
 * whose Python cannot serve the FMU (another version: two Pythons cannot share a process).
 *
 *   fmi2_server LOADER      (LOADER: the FMU's binaries/linux64/<id>.so; the socket is fd 3)
 *
 * Started by the FMU's loader in the host (fmi2_loader.c) with a socket as fd 3; loads LOADER,
 * which here, with no Python in the process, starts the interpreter the FMU carries; then answers
 * requests (fmi2_remote.h) until fmi2FreeInstance or the end of the socket. The FMU's messages go
 * back to the host as log frames, during the call that logs them.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_remote.h"

/* the functions the server serves (fmi2_table.h less the directional derivatives) */
#define FMI2_SERVED(X) \
    X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode) \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) \
    X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate) X(DoStep) X(CancelStep) X(GetStatus) \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define X(name) fmi2##name##TYPE* name;
    FMI2_SERVED(X)
#undef X
} fmu;

/* The FMU's messages: a log frame to the host, at once (within the call). */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)instance;
    /* the front passes every message as "%s" with the text as its argument */
    va_list args;
    va_start(args, message);
    const char* text = (message && strcmp(message, "%s") == 0) ? va_arg(args, const char*) : message;
    va_end(args);
    Buf b = {0};
    put_i32(&b, status);
    put_str(&b, category);
    put_str(&b, text);
    send_frame(REMOTE_FD, FRAME_LOG, &b);
    free(b.data);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* The values of n variables of size each, read from the request, for a set call. */
#define MAX_N (1u << 20)

static int serve(void)
{
    fmi2Component c = NULL;
    Buf in = {0}, out = {0};
    for (;;) {
        int32_t fn;
        if (recv_frame(REMOTE_FD, &fn, &in))
            return c ? 1 : 0;
        buf_reset(&out);
        put_i32(&out, 0);                 /* the status, written at the end */
        int32_t status = fmi2OK;
        uint64_t n;
        switch (fn) {
        case R_INSTANTIATE: {
            const char* name = get_str(&in);
            const char* guid = get_str(&in);
            const char* uri = get_str(&in);
            int32_t type = get_i32(&in), visible = get_i32(&in), logging = get_i32(&in);
            c = in.bad ? NULL : fmu.Instantiate(name, (fmi2Type)type, guid, uri, &callbacks, visible, logging);
            status = c ? fmi2OK : fmi2Error;
            break;
        }
        case R_FREE_INSTANCE:
            if (c)
                fmu.FreeInstance(c);
            send_frame(REMOTE_FD, FRAME_RESULT, &out);
            return 0;
        case R_SET_DEBUG_LOGGING: {
            int32_t on = get_i32(&in);
            n = get_u64(&in);
            if (n > MAX_N)
                return 2;
            const char** cats = calloc(n ? n : 1, sizeof *cats);
            for (uint64_t i = 0; cats && i < n; i++)
                cats[i] = get_str(&in);
            status = cats ? fmu.SetDebugLogging(c, on, n, cats) : fmi2Error;
            free(cats);
            break;
        }
        case R_SETUP_EXPERIMENT: {
            int32_t tol_def = get_i32(&in);
            double tol = get_f64(&in), start = get_f64(&in);
            int32_t stop_def = get_i32(&in);
            double stop = get_f64(&in);
            status = fmu.SetupExperiment(c, tol_def, tol, start, stop_def, stop);
            break;
        }
        case R_ENTER_INIT: status = fmu.EnterInitializationMode(c); break;
        case R_EXIT_INIT: status = fmu.ExitInitializationMode(c); break;
        case R_TERMINATE: status = fmu.Terminate(c); break;
        case R_RESET: status = fmu.Reset(c); break;
        case R_CANCEL_STEP: status = fmu.CancelStep(c); break;
        case R_DO_STEP: {
            double t = get_f64(&in), h = get_f64(&in);
            int32_t no_set = get_i32(&in);
            status = fmu.DoStep(c, t, h, no_set);
            break;
        }
        case R_GET_REAL: case R_GET_INTEGER: case R_GET_BOOLEAN: case R_GET_STRING:
        case R_SET_REAL: case R_SET_INTEGER: case R_SET_BOOLEAN: case R_SET_STRING: {
            n = get_u64(&in);
            if (n > MAX_N)
                return 2;
            const fmi2ValueReference* vr = buf_get(&in, n * sizeof *vr);
            size_t size = (fn == R_GET_REAL || fn == R_SET_REAL) ? sizeof(fmi2Real)
                          : (fn == R_GET_STRING || fn == R_SET_STRING) ? sizeof(fmi2String) : sizeof(fmi2Integer);
            void* values = calloc(n ? n : 1, size);
            if (!values || in.bad) {
                free(values);
                status = fmi2Error;
                break;
            }
            if (fn == R_SET_STRING) {
                for (uint64_t i = 0; i < n; i++)
                    ((fmi2String*)values)[i] = get_str(&in);
            } else if (fn >= R_SET_REAL) {
                const void* src = buf_get(&in, n * size);
                if (src)
                    memcpy(values, src, n * size);
            }
            switch (fn) {
            case R_GET_REAL: status = fmu.GetReal(c, vr, n, values); break;
            case R_GET_INTEGER: status = fmu.GetInteger(c, vr, n, values); break;
            case R_GET_BOOLEAN: status = fmu.GetBoolean(c, vr, n, values); break;
            case R_GET_STRING: status = fmu.GetString(c, vr, n, values); break;
            case R_SET_REAL: status = fmu.SetReal(c, vr, n, values); break;
            case R_SET_INTEGER: status = fmu.SetInteger(c, vr, n, values); break;
            case R_SET_BOOLEAN: status = fmu.SetBoolean(c, vr, n, values); break;
            default: status = fmu.SetString(c, vr, n, values); break;
            }
            if (fn == R_GET_STRING) {
                for (uint64_t i = 0; i < n; i++)
                    put_str(&out, status <= fmi2Warning ? ((fmi2String*)values)[i] : "");
            } else if (fn < R_SET_REAL) {
                buf_put(&out, values, n * size);
            }
            free(values);
            break;
        }
        case R_GET_STATUS: case R_GET_REAL_STATUS: case R_GET_INTEGER_STATUS: case R_GET_BOOLEAN_STATUS:
        case R_GET_STRING_STATUS: {
            fmi2StatusKind kind = (fmi2StatusKind)get_i32(&in);
            if (fn == R_GET_REAL_STATUS) {
                fmi2Real v = 0;
                status = fmu.GetRealStatus(c, kind, &v);
                put_f64(&out, v);
            } else if (fn == R_GET_STRING_STATUS) {
                fmi2String v = NULL;
                status = fmu.GetStringStatus(c, kind, &v);
                put_str(&out, v);
            } else {
                fmi2Integer v = 0;
                fmi2Status s = fmi2OK;
                status = fn == R_GET_STATUS ? fmu.GetStatus(c, kind, &s)
                         : fn == R_GET_INTEGER_STATUS ? fmu.GetIntegerStatus(c, kind, &v)
                                                      : fmu.GetBooleanStatus(c, kind, &v);
                put_i32(&out, fn == R_GET_STATUS ? (int32_t)s : v);
            }
            break;
        }
        case R_GET_STATE: {
            fmi2FMUstate state = (fmi2FMUstate)(uintptr_t)get_u64(&in);
            status = fmu.GetFMUstate(c, &state);
            put_u64(&out, (uint64_t)(uintptr_t)state);
            break;
        }
        case R_SET_STATE: status = fmu.SetFMUstate(c, (fmi2FMUstate)(uintptr_t)get_u64(&in)); break;
        case R_FREE_STATE: {
            fmi2FMUstate state = (fmi2FMUstate)(uintptr_t)get_u64(&in);
            status = fmu.FreeFMUstate(c, &state);
            put_u64(&out, (uint64_t)(uintptr_t)state);
            break;
        }
        case R_STATE_SIZE: {
            size_t size = 0;
            status = fmu.SerializedFMUstateSize(c, (fmi2FMUstate)(uintptr_t)get_u64(&in), &size);
            put_u64(&out, size);
            break;
        }
        case R_SERIALIZE_STATE: {
            fmi2FMUstate state = (fmi2FMUstate)(uintptr_t)get_u64(&in);
            n = get_u64(&in);
            fmi2Byte* bytes = n <= REMOTE_MAX ? malloc(n ? n : 1) : NULL;
            status = bytes ? fmu.SerializeFMUstate(c, state, bytes, n) : fmi2Error;
            if (bytes && status <= fmi2Warning)
                buf_put(&out, bytes, n);
            free(bytes);
            break;
        }
        case R_DESERIALIZE_STATE: {
            n = get_u64(&in);
            const fmi2Byte* bytes = buf_get(&in, n);
            fmi2FMUstate state = NULL;
            status = bytes ? fmu.DeSerializeFMUstate(c, bytes, n, &state) : fmi2Error;
            put_u64(&out, (uint64_t)(uintptr_t)state);
            break;
        }
        default:
            return 2;
        }
        memcpy(out.data, &status, sizeof status);
        if (send_frame(REMOTE_FD, FRAME_RESULT, &out))
            return 1;
    }
}

int main(int argc, char** argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: fmi2_server LOADER (the FMU's binaries/linux64/<id>.so; the socket on fd 3)\n");
        return 2;
    }
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi2_server: %s\n", dlerror());
        return 3;
    }
#define X(name) \
    if (!(fmu.name = (fmi2##name##TYPE*)dlsym(lib, "fmi2" #name))) { \
        fprintf(stderr, "fmi2_server: %s has no fmi2" #name "\n", argv[1]); \
        return 4; \
    }
    FMI2_SERVED(X)
#undef X
    return serve();
}
