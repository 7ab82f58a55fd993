"""A Python FMI host in ctypes alone (no numpy, no FMPy), as FMPy's FMU2Slave calls an FMU.

    python ctypes_host.py BINARY GUID RESOURCE_URI STEP N_STEPS N_IN {VR VALUE} N_OUT {VR}

The arguments of fmi_host.c for one FMU (generic_host.fmu_arguments); instantiates with logging
off, sets the inputs once, steps, prints the outputs (%.17g) one per line, as fmi_host does, and
every logged message to stderr. Exit 5 if fmi2Instantiate fails, 6 if another call does. Standard
library only, so it runs in any Python 3 here (pyenv's 3.9 to 3.13, Debian's without numpy).
"""

import ctypes
import sys

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                          ctypes.c_char_p)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]


def _log(env, name, status, category, fmt, arg):
    print(f"[{status}] {(arg or b'').decode(errors='replace')}", file=sys.stderr)


def main(argv):
    binary, guid, uri, step, n_steps, n_in = argv[0], argv[1], argv[2], float(argv[3]), int(argv[4]), int(argv[5])
    rest = argv[6:]
    inputs = [(int(rest[2 * i]), float(rest[2 * i + 1])) for i in range(n_in)]
    outputs = [int(x) for x in rest[2 * n_in + 1:]]
    lib = ctypes.CDLL(binary)
    logger = LOGGER(_log)
    callbacks = Callbacks(logger, None, None, None, None)
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    c = lib.fmi2Instantiate(b"host", 1, guid.encode(), uri.encode(), ctypes.byref(callbacks), 0, 0)
    if not c:
        print("ctypes_host: fmi2Instantiate failed", file=sys.stderr)
        return 5
    c = ctypes.c_void_p(c)
    lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                        ctypes.c_int, ctypes.c_double]
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    vr_in = (ctypes.c_uint * len(inputs))(*[v for v, _ in inputs])
    val_in = (ctypes.c_double * len(inputs))(*[x for _, x in inputs])
    vr_out = (ctypes.c_uint * len(outputs))(*outputs)
    val_out = (ctypes.c_double * len(outputs))()
    calls = [lambda: lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), lambda: lib.fmi2EnterInitializationMode(c),
             lambda: lib.fmi2ExitInitializationMode(c), lambda: lib.fmi2SetReal(c, vr_in, len(inputs), val_in)]
    calls += [lambda k=k: lib.fmi2DoStep(c, k * step, step, 1) for k in range(n_steps)]
    calls += [lambda: lib.fmi2GetReal(c, vr_out, len(outputs), val_out)]
    for call in calls:
        if call() > 1:
            print("ctypes_host: an FMI call failed", file=sys.stderr)
            return 6
    for v in val_out:
        print("%.17g" % v)
    sys.stdout.flush()
    lib.fmi2Terminate(c)
    lib.fmi2FreeInstance(c)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
