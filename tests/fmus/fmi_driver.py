"""A minimal fmpy driver for tests: one FMU instance with name-based set/get."""

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Driven:
    """Instantiate an FMU with fmpy and address variables by name."""

    def __init__(self, path, instance="test", parameters=None, start_time=0.0, init=True):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        self.fmu.instantiate(loggingOn=True)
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

    def get(self, names):
        return self.fmu.getReal([self.vars[n].valueReference for n in names])

    def set_many(self, names, values):
        self.fmu.setReal([self.vars[n].valueReference for n in names], list(values))

    def close(self):
        self.fmu.terminate()
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.dll.finalizePythonInterpreter()
        self.fmu.freeLibrary()
