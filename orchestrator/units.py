"""Co-simulation units the master steps: an FMU through fmpy, or the same
component object in-process (no FMI, to measure FMI overhead).

Both expose ``inputs`` (names, in the order ``set_inputs`` takes them),
``outputs`` (names), ``set_inputs(values, rates)``, ``do_step(t, h)`` and
``get_outputs() -> list``.  No physics here.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InputError, SimulationError
from ..fmus.archive import safe_extract

RATE_SUFFIX = "_rate"


class ComponentUnit:
    """A component object stepped directly with the same integrators the FMU uses."""

    def __init__(self, name, component):
        from ..components import integrators

        self.name, self.comp, self._adv = name, component, integrators.advance
        self.inputs = [v.name for v in component.INPUTS]
        self.outputs = [v.name for v in component.OUTPUTS]
        self._u = component.default_inputs()
        self._r = np.zeros_like(self._u)
        self._x = None
        self._t = 0.0

    def initialize(self, t0):
        self._t = t0
        self._x = self.comp.initial_state(t0, self._u.copy())

    def set_inputs(self, values, rates=None):
        self._u[:] = values
        if rates is None:
            self._r[:] = 0.0
        else:
            self._r[:] = rates

    def do_step(self, t, h):
        c, u = self.comp, self._u
        if self._r.any():
            u0, r = u.copy(), self._r.copy()
            x = self._adv(c, t, h, self._x, lambda tt: u0 + r * (tt - t))
            u[:] = u0 + r * h
        else:
            x = self._adv(c, t, h, self._x, u)
        self._x, _ = c.update_mode(t + h, x, u)
        self._t = t + h
        if not np.all(np.isfinite(self._x)):
            raise SimulationError(f"component {self.name}: state not finite at t = {t + h:.6f} s")

    def get_outputs(self):
        x = self._x if self._x is not None else self.comp.initial_state(self._t, self._u.copy())
        return self.comp.outputs(self._t, x, self._u).tolist()

    def terminate(self):
        pass


class FMUUnit:
    """An FMI 2.0 co-simulation FMU through fmpy's FMU2Slave."""

    def __init__(self, name, fmu_path: Path, parameters: dict, logger=None, workdir=None):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.path = Path(fmu_path)
        self.md = read_model_description(str(self.path))
        self._dir = Path(workdir or tempfile.mkdtemp(prefix=f"topfuel_{name}_"))
        safe_extract(self.path, self._dir)
        vars_ = {v.name: v for v in self.md.modelVariables}
        self.vars = vars_
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input" and not v.name.endswith(RATE_SUFFIX)]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self._vr_in = [vars_[n].valueReference for n in self.inputs]
        self._vr_rate = [vars_[n + RATE_SUFFIX].valueReference if n + RATE_SUFFIX in vars_ else None for n in self.inputs]
        self._has_rates = all(v is not None for v in self._vr_rate)
        self._vr_out = [vars_[n].valueReference for n in self.outputs]
        self._bool_out = [vars_[n].type == "Boolean" for n in self.outputs]
        for pname in parameters:
            v = vars_.get(pname)
            if v is None or v.causality != "parameter":
                raise InputError(f"component {name} ({self.path.name}): the FMU has no parameter {pname!r}")
        self._params = parameters
        self._messages, self._errors = [], []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self._dir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self._logger = logger
        from fmpy.fmi2 import (fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, calloc, free)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb                  # keep alive as long as the instance
        try:
            self.fmu.instantiate(loggingOn=True, callbacks=cb)
        except Exception:
            raise SimulationError(f"component {name}: {self.path}: instantiation failed: {self.last_message()}") from None
        self._rates_zero = [0.0] * len(self.inputs)

    def _log(self, component_environment, instance_name, status, category, message, *args):
        msg = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
        self._messages.append(msg)
        if status >= 3:                         # fmi2Error / fmi2Fatal
            self._errors.append(msg)
        if self._logger is not None and status > 0:
            self._logger(f"{self.name}: {msg}")

    def last_message(self):
        return self._messages[-1] if self._messages else "no message logged"

    def initialize(self, t0, stop_time=None):
        from fmpy.fmi1 import FMICallException

        f = self.fmu
        try:
            f.setupExperiment(startTime=t0, stopTime=stop_time)
            if self._params:
                vrs = [self.vars[n].valueReference for n in self._params]
                f.setReal(vrs, [float(v) for v in self._params.values()])
            f.enterInitializationMode()
            self._init_inputs = True
        except FMICallException as exc:
            raise SimulationError(f"component {self.name}: initialization failed: {self.last_message()}") from None

    def exit_initialization(self):
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.exitInitializationMode()
        except FMICallException:
            raise SimulationError(f"component {self.name}: initialization failed: {self.last_message()}") from None
        if self._errors:
            # pythonfmu 0.7.0 cannot return fmi2Error here: the FMU logs the error instead
            raise InputError(f"component {self.name} ({self.path.name}): {self._errors[0].strip().splitlines()[0]}")

    def set_inputs(self, values, rates=None):
        f = self.fmu
        f.setReal(self._vr_in, values)
        if self._has_rates:
            f.setReal(self._vr_rate, self._rates_zero if rates is None else rates)

    def do_step(self, t, h):
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except FMICallException:
            raise SimulationError(f"component {self.name}: step at t = {t:.6f} s failed: {self.last_message()}") from None

    def get_outputs(self):
        return self.fmu.getReal(self._vr_out)

    def terminate(self):
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        except Exception:
            pass
        shutil.rmtree(self._dir, ignore_errors=True)
