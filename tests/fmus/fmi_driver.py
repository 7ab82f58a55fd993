"""A minimal fmpy driver for tests: one FMU instance with name-based set/get; and the FMU files
loaded as the study loads them (pythonfmu's hooks)."""

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


def _collecting_callbacks(messages):
    """FMI callbacks whose logger appends to ``messages`` (fmpy's logger proxy is one per process:
    the master's message routing, reused here, tells the instances apart)."""
    import ctypes

    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    from triwheel.core.fmi import slave as fmu_slave
    route = next(fmu_slave._ROUTE_IDS)
    fmu_slave._ROUTES[route] = messages
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmu_slave._ROUTING_LOGGER
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    callbacks.componentEnvironment = ctypes.c_void_p(route)
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks


class Driven:
    """Instantiate an FMU with fmpy and address variables by name."""

    def __init__(self, path, instance="test", parameters=None, start_time=0.0, init=True):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        self.messages = []                # (status, text) of every message the FMU logs
        self.fmu.instantiate(callbacks=_collecting_callbacks(self.messages), loggingOn=True)
        for name, value in (parameters or {}).items():
            self.set(name, value)
        if init:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()

    def set(self, name, value):
        v = self.vars[name]
        {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
         "String": self.fmu.setString}[v.type]([v.valueReference], [value])

    def errors(self) -> str:
        """The error messages logged since the last call of this method."""
        text = "\n".join(m for status, m in self.messages if status == "error")
        self.messages.clear()
        return text

    def get(self, names):
        return self.fmu.getReal([self.vars[n].valueReference for n in names])

    def set_many(self, names, values):
        self.fmu.setReal([self.vars[n].valueReference for n in names], list(values))

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:          # not allowed in the instance's state (e.g. after fmi2Error)
            pass
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.dll.finalizePythonInterpreter()
        self.fmu.freeLibrary()


def fmu_file(path):
    """An FMU file loaded as triwheel's runs load it (with pythonfmu's importer hooks)."""
    from triwheel.study.section_v.run import fmu_library
    return fmu_library().load(path)
