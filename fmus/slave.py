"""Generic pythonfmu co-simulation slave wrapping one ``Component``.

Everything the FMU exposes is derived from the component's declarations
(``PARAMETERS``, ``INPUTS``, ``OUTPUTS``, ``STATES``, ``FEEDTHROUGH``); a
generated main script only names the class::

    class RearTire(TopfuelSlave):
        component_class = RearTireComponent

Value references, in registration order: parameters, inputs, one
``<input>_rate`` per Real input, outputs (see :func:`layout`).

Inputs over a step: the component sees ``u(t) = u0 + rate * (t - t0)``
(first-order hold).  pythonfmu has no ``fmi2SetRealInputDerivatives``, so a
master supplies the slopes through the ``*_rate`` inputs; a host that never
sets them gets zero-order hold.  Rates persist until set again, and after a
step the inputs hold their extrapolated end values ``u0 + rate * h``.

Outputs are computed lazily from the current time, state and inputs on the
first read after a change (so direct-feedthrough outputs are right as soon as
inputs are set, without a step) and cached until the next set or step.

Failures.  pythonfmu 0.7.0 turns a Python exception into fmi2Fatal with the
message "unknown error", and the process then crashes (segfault) at the next
FMU call or instantiation, measured; it has no way to return fmi2Error.  So
no exception leaves this class: every error is logged through ``self.log``
with status Error (or Discard) naming the component, the variable, the value
and the time, and

* invalid parameters at ``exit_initialization_mode`` (InputError from
  ``Component(**params)``): logged with status **fmi2Error** during the call,
  which itself returns fmi2OK; every later ``do_step`` returns False
  (**fmi2Discard**) and logs the reason again.  A master must watch the
  log callback for status >= fmi2Error.
* a non-finite state after a step, or an exception inside the physics:
  logged (status Discard), ``do_step`` returns False (**fmi2Discard**); the
  state stays at the start of the step.
* a fixed parameter set after initialization, an invalid tunable value, a
  set of an output or a wrong-typed value reference: logged (Error), the
  value is ignored and the next ``do_step`` returns False.

This module is bundled into every FMU (``resources/topfuel/fmus/slave.py``):
it may import only pythonfmu, numpy and ``topfuel.components``/``errors``.
"""
from __future__ import annotations

import math
import sys
import traceback
from typing import ClassVar

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from ..components import integrators
from ..errors import InputError

RATE_SUFFIX = "_rate"

#: DefaultExperiment of every FMU (``fmpy simulate <fmu>`` on its own):
#: a full race from the declared start values.
DEFAULT_START, DEFAULT_STOP, DEFAULT_STEP = 0.0, 4.5, 0.005

# variable kinds in the value-reference tables
_NONE, _PARAM, _INPUT, _RATE, _OUTPUT = range(5)


def layout(component_class) -> list[tuple[str, str, object]]:
    """The FMU variables of a component, in value-reference order:
    ``(kind, name, var)`` with kind ``parameter|input|rate|output``; for a
    rate, ``var`` is the Real input it belongs to."""
    c = component_class
    rows = [("parameter", v.name, v) for v in c.PARAMETERS]
    rows += [("input", v.name, v) for v in c.INPUTS]
    rows += [("rate", v.name + RATE_SUFFIX, v) for v in c.INPUTS if v.type == "Real"]
    rows += [("output", v.name, v) for v in c.OUTPUTS]
    return rows


#: references to the main-script module dicts, one per instantiation: the
#: C layer of pythonfmu 0.7.0 (findClass) calls Py_DECREF on the borrowed
#: module dict at every fmi2Instantiate; a main script whose class defines
#: no functions then has its globals freed, and the second instantiation
#: crashes (segfault, measured).  Each __init__ adds back the reference taken.
_MODULE_DICT_REFS: list = []


def _typed(v):
    return {"Real": Real, "Boolean": Boolean, "Integer": Integer}[v.type]


class TopfuelSlave(Fmi2Slave):
    """pythonfmu slave for ``component_class`` (set by a subclass)."""

    component_class: ClassVar[type] = None
    author = "topfuel"
    license = "MIT"
    version = "0.1.0"
    log_categories = {
        "logStatusWarning": "Log messages with fmi2Warning status.",
        "logStatusDiscard": "Log messages with fmi2Discard status.",
        "logStatusError": "Log messages with fmi2Error status.",
        "logStatusFatal": "Log messages with fmi2Fatal status.",
        "logEvents": "Discrete mode changes (e.g. clutch lock).",
        "logAll": "Log all messages.",
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        main = sys.modules.get(type(self).__module__)
        if main is not None:
            _MODULE_DICT_REFS.append(main.__dict__)
        cls = self.component_class
        if cls is None:
            raise TypeError(f"{type(self).__name__}: component_class is not set")  # build-time bug
        self.description = cls.description or f"topfuel {cls.name} ({cls.implementation})"
        self.default_experiment = DefaultExperiment(DEFAULT_START, DEFAULT_STOP, DEFAULT_STEP)
        self._cname = f"{cls.name}[{self.instance_name}]"

        rows = layout(cls)
        n = len(rows)
        self._vals = [0.0] * n            # value of every variable, by value reference
        self._kind = [_NONE] * n          # kind, by value reference
        self._slot = [0] * n              # index in PARAMETERS / INPUTS / OUTPUTS
        self._pvars = cls.PARAMETERS
        self._ni = len(cls.INPUTS)
        self._no = len(cls.OUTPUTS)
        real, boolean, integer = set(), set(), set()
        by_type = {"Real": real, "Boolean": boolean, "Integer": integer}
        i_in = {v.name: i for i, v in enumerate(cls.INPUTS)}
        counters = {"parameter": 0, "input": 0, "output": 0}
        for vr, (kind, name, v) in enumerate(rows):
            if kind == "rate":
                self._kind[vr], self._slot[vr] = _RATE, i_in[v.name]
                self._vals[vr] = 0.0
                real.add(vr)
                var = Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                           description=f"first-order-hold slope of {v.name} over the next step (0: hold)")
            else:
                slot = counters[kind]
                counters[kind] += 1
                self._slot[vr] = slot
                by_type[v.type].add(vr)
                cont = Fmi2Variability.continuous if v.type == "Real" else Fmi2Variability.discrete
                if kind == "parameter":
                    self._kind[vr] = _PARAM
                    var = _typed(v)(name, causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable if v.tunable else Fmi2Variability.fixed,
                                    initial=Fmi2Initial.exact, description=v.description)
                elif kind == "input":
                    self._kind[vr] = _INPUT
                    var = _typed(v)(name, causality=Fmi2Causality.input, variability=cont,
                                    description=v.description)
                else:
                    self._kind[vr] = _OUTPUT
                    var = _typed(v)(name, causality=Fmi2Causality.output, variability=cont,
                                    initial=Fmi2Initial.calculated, description=v.description)
                self._vals[vr] = bool(v.start) if v.type == "Boolean" else (
                    int(v.start) if v.type == "Integer" else float(v.start))
            var.getter = (lambda vr=vr: self._get1(vr))
            var.setter = (lambda value, vr=vr: self._set1(vr, value))
            self.register_variable(var, nested=False)
        self._real, self._bool, self._int = frozenset(real), frozenset(boolean), frozenset(integer)
        self._o0 = n - self._no           # first output value reference (outputs are last)
        self._i0 = len(cls.PARAMETERS)
        self._u = np.array([float(v.start) for v in cls.INPUTS], dtype=float)
        self._rate = np.zeros(self._ni)
        self._foh = False                 # some rate may be non-zero
        self._t = DEFAULT_START
        self._x = None                    # state; None until exit_initialization_mode
        self._comp = None                 # component; provisional before initialization ends
        self._running = False             # exit_initialization_mode succeeded
        self._y_valid = False
        self._y_start = list(self._vals[self._o0:])
        self._error = None                # first error logged (next do_step -> Discard)

    # -- FMI life cycle -------------------------------------------------------------
    # No Python exception may leave these methods: pythonfmu 0.7.0 turns one
    # into fmi2Fatal and the process then crashes at the next FMU call or
    # instantiation (measured, segfault).  Errors are logged instead, with
    # status Error, and the next do_step returns False (fmi2Discard).
    def setup_experiment(self, start_time=0.0, stop_time=None, tolerance=None):
        self._t = float(start_time)
        self._y_valid = False

    def enter_initialization_mode(self):
        self._y_valid = False

    def exit_initialization_mode(self):
        try:
            comp = self._build()
            x = np.asarray(comp.initial_state(self._t, self._u.copy()), dtype=float)
        except InputError as exc:
            self._fail(f"initialization failed: {exc}")
            return
        except Exception as exc:
            self._fail(f"initialization failed at t = {self._t:g} s: {type(exc).__name__}: {exc}\n"
                       f"{traceback.format_exc(limit=-3)}")
            return
        bad = self._nonfinite(x)
        if bad is not None:
            self._fail(f"initialization failed: initial state {bad} is not finite at t = {self._t:g} s")
            return
        self._comp, self._x, self._running = comp, x, True
        self._y_valid = False

    def do_step(self, current_time, step_size):
        if not self._running or self._error is not None:
            self.log(f"{self._cname}: cannot step from t = {current_time:.9g} s: "
                     f"{self._error or 'not initialized'}", Fmi2Status.discard)
            return False
        comp = self._comp
        t, h = current_time, step_size
        u = self._u
        try:
            if self._foh and self._rate.any():
                u0, r = u.copy(), self._rate.copy()
                x = integrators.advance(comp, t, h, self._x, lambda tt: u0 + r * (tt - t))
                u_end = u0 + r * h
            else:
                self._foh = False
                x = integrators.advance(comp, t, h, self._x, u)
                u_end = u
            x, changed = comp.update_mode(t + h, x, u_end)
            if not math.isfinite(float(np.sum(x))):
                self.log(f"{self._cname}: state {self._nonfinite(x)} is not finite at t = {t + h:.9g} s "
                         f"(step from t = {t:.9g} s, h = {h:.6g} s)", Fmi2Status.discard)
                return False
        except Exception as exc:  # physics failure: say where, let the master decide
            self.log(f"{self._cname}: step t = {t:.9g} s, h = {h:.6g} s failed: "
                     f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=-3)}", Fmi2Status.discard)
            return False
        if u_end is not u:
            u[:] = u_end
            self._vals[self._i0:self._i0 + self._ni] = u_end.tolist()
        if changed:
            self.log(f"{self._cname}: mode {comp.mode} at t = {t + h:.9g} s", Fmi2Status.ok, "logEvents")
        self._x = x
        self._t = t + h
        self._y_valid = False
        return True

    def terminate(self):
        pass

    # -- helpers ----------------------------------------------------------------------
    def _fail(self, msg, status=Fmi2Status.error):
        """Log an error; the next do_step returns False (fmi2Discard)."""
        if self._error is None:
            self._error = msg
        self.log(f"{self._cname}: {msg}", status)

    def _params(self) -> dict:
        vals, kind, slot = self._vals, self._kind, self._slot
        return {self._pvars[slot[vr]].name: vals[vr] for vr in range(len(vals)) if kind[vr] == _PARAM}

    def _build(self):
        """A component from the current parameter values (raises InputError)."""
        return self.component_class(**self._params())

    def _nonfinite(self, x):
        states = self.component_class.STATES
        for s, val in zip(states, np.asarray(x, dtype=float).ravel().tolist()):
            if not math.isfinite(val):
                return f"{s.name} = {val}"
        if len(x) != len(states):
            return f"vector of size {len(x)} (expected {len(states)})"
        return None

    def _refresh(self):
        """Recompute all outputs into the value table (never raises)."""
        comp, x = self._comp, self._x
        self._y_valid = True
        try:
            if not self._running:
                # instantiated / initialization mode: outputs of a provisional
                # component at its initial state (declared starts while the
                # parameters are invalid: exit_initialization_mode reports that)
                try:
                    comp = self._build()
                    x = comp.initial_state(self._t, self._u.copy())
                except Exception:
                    self._vals[self._o0:] = self._y_start
                    return
            y = comp.outputs(self._t, x, self._u)
            y = y.tolist() if hasattr(y, "tolist") else [float(v) for v in y]
            if len(y) != self._no:
                self._fail(f"outputs() returned {len(y)} values for {self._no} declared outputs")
                return
        except Exception as exc:
            self._fail(f"outputs at t = {self._t:.9g} s failed: {type(exc).__name__}: {exc}\n"
                       f"{traceback.format_exc(limit=-3)}")
            return
        self._vals[self._o0:] = y

    def _get1(self, vr):
        if vr >= self._o0 and not self._y_valid:
            self._refresh()
        return self._vals[vr]

    def _set1(self, vr, value):
        kind = self._kind[vr] if 0 <= vr < len(self._kind) else _NONE
        if kind == _INPUT:
            self._vals[vr] = value
            self._u[self._slot[vr]] = value
        elif kind == _RATE:
            self._vals[vr] = value
            self._rate[self._slot[vr]] = value
            self._foh = True
        elif kind == _PARAM:
            self._set_parameter(vr, value)
        else:
            name = self.vars[vr].name if vr in self.vars else "?"
            self._fail(f"variable {name} (value reference {vr}) cannot be set")
        self._y_valid = False

    def _set_parameter(self, vr, value):
        var = self._pvars[self._slot[vr]]
        if not self._running:
            self._vals[vr] = value          # validated at exit_initialization_mode
            return
        if not var.tunable:
            self._fail(f"parameter {var.name} is fixed: it cannot change after initialization "
                       f"(t = {self._t:g} s, value {value!r} ignored)")
            return
        comp = self._comp
        old = getattr(comp.p, var.name)
        try:
            setattr(comp.p, var.name, var.check(value, comp.name))
            comp.check_parameters()
            comp.setup()
        except Exception as exc:
            setattr(comp.p, var.name, old)
            try:
                comp.setup()
            except Exception:
                pass
            self._fail(f"at t = {self._t:g} s: {exc} (value ignored)")
            return
        self._vals[vr] = value

    def _bad_type(self, what, vrs, default):
        self._fail(f"{what} of a value reference of another type in {list(vrs)}")
        return [default] * len(vrs)

    # -- fast FMI accessors (the pythonfmu defaults call a closure per value) --------
    def get_real(self, vrs):
        if not self._real.issuperset(vrs):
            return self._bad_type("getReal", vrs, math.nan)
        if not self._y_valid and vrs and max(vrs) >= self._o0:
            self._refresh()
        vals = self._vals
        return [vals[vr] for vr in vrs]

    def set_real(self, vrs, values):
        if not self._real.issuperset(vrs):
            self._bad_type("setReal", vrs, None)
            return
        kind, slot, vals, u = self._kind, self._slot, self._vals, self._u
        for vr, value in zip(vrs, values):
            if kind[vr] == _INPUT:
                vals[vr] = value
                u[slot[vr]] = value
            else:
                self._set1(vr, value)
        self._y_valid = False

    def get_boolean(self, vrs):
        if not self._bool.issuperset(vrs):
            return self._bad_type("getBoolean", vrs, False)
        return [bool(self._get1(vr)) for vr in vrs]

    def set_boolean(self, vrs, values):
        if not self._bool.issuperset(vrs):
            self._bad_type("setBoolean", vrs, None)
            return
        for vr, value in zip(vrs, values):
            self._set1(vr, bool(value))

    def get_integer(self, vrs):
        if not self._int.issuperset(vrs):
            return self._bad_type("getInteger", vrs, 0)
        return [int(self._get1(vr)) for vr in vrs]

    def set_integer(self, vrs, values):
        if not self._int.issuperset(vrs):
            self._bad_type("setInteger", vrs, None)
            return
        for vr, value in zip(vrs, values):
            self._set1(vr, int(value))

    def get_string(self, vrs):
        return self._bad_type("getString", vrs, "")

    def set_string(self, vrs, values):
        self._bad_type("setString", vrs, None)
