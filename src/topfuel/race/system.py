"""The connected system as plain component objects (no FMI): the wiring the
SSD describes, an evaluation schedule for outputs with direct feedthrough,
and a parameter path from the .ssv files into the component constructors.

Used by the monolithic reference (one ODE) and by the in-process master
(the same fixed-step algorithm without FMI, to measure FMI overhead).
"""
from __future__ import annotations

import re

import numpy as np

from topfuel.components import component_class
from topfuel.errors import InputError
from topfuel.race.implementations import load_race_system as load_system, use_implementations
from topfuel.orchestrator.ssp_loader import SystemSpec


def parse_param_overrides(items) -> dict[str, dict[str, float]]:
    """``["RearTire.traction_scale=1.2", ...]`` -> {"RearTire": {"traction_scale": 1.2}}."""
    out: dict[str, dict[str, float]] = {}
    for item in items or ():
        m = re.fullmatch(r"\s*([A-Za-z_]\w*)\.([A-Za-z_]\w*)\s*=\s*(\S+)\s*", item)
        if not m:
            raise InputError(f"--param {item!r}: expected Component.name=value")
        comp, name, raw = m.groups()
        try:
            val = float(raw)
        except ValueError:
            raise InputError(f"--param {item!r}: value {raw!r} is not a number") from None
        out.setdefault(comp, {})[name] = val
    return out


class ComponentSystem:
    """Components instantiated from an SSD with their parameters, wired by its connections."""

    def __init__(self, spec: SystemSpec | None = None, overrides: dict | None = None, use: dict | None = None):
        self.spec = spec if spec is not None else load_system()
        overrides = overrides or {}
        use = use or {}
        if use:   # each implementation with its own parameter set (parameters/<FMU>.ssv)
            self.spec = use_implementations(self.spec, use)
        for cname in overrides:
            if cname not in self.spec.components:
                from topfuel.orchestrator.suggest import suggestion
                raise InputError(f"--param: the system has no component {cname!r}"
                                 f"{suggestion(cname, self.spec.components)}")
        self.names = list(self.spec.components)
        self.comps = []
        for n in self.names:
            cs = self.spec.components[n]
            iface, impl = cs.interface
            impl = use.get(n, impl)
            cls = component_class(iface, impl)
            params = dict(cs.parameters)
            params.update(overrides.get(n, {}))
            known = {v.name for v in cls.PARAMETERS}
            for k in params:
                if k not in known:
                    where = cs.parameter_files[0] if cs.parameter_files and k in cs.parameters else "--param"
                    from topfuel.orchestrator.suggest import suggestion
                    raise InputError(f"{where}: component {n} ({cls.__name__}) has no parameter {k!r}"
                                     f"{suggestion(k, known)}")
            self.comps.append(cls(**params))
        # connections as index maps
        self.links = []     # (src comp, src output idx, dst comp, dst input idx)
        for c in self.spec.connections:
            si, di = self.names.index(c.start_element), self.names.index(c.end_element)
            so = self.comps[si].index(self.comps[si].OUTPUTS).get(c.start_connector)
            dn = self.comps[di].index(self.comps[di].INPUTS).get(c.end_connector)
            if so is None or dn is None:
                raise InputError(f"{self.spec.path}: connection {c} does not match the component declarations")
            self.links.append((si, so, di, dn))
        #: the inputs of each component as Python floats (the physics runs on floats; numpy
        #: scalars from indexing an output array cost several times more per operation)
        self.inputs = [c.default_inputs().tolist() for c in self.comps]
        #: per source component: (output index, destination component, input index)
        self._feeds = [[(so, di, dn) for si, so, di, dn in self.links if si == ci] for ci in range(len(self.comps))]
        self.n_states = [len(c.STATES) for c in self.comps]
        self.offsets = np.concatenate([[0], np.cumsum(self.n_states)]).astype(int)
        self.schedule = self._schedule()
        self.outputs = [np.array([v.start for v in c.OUTPUTS]) for c in self.comps]
        self._last_t, self._last_x, self._last_xs = None, None, None

    def _schedule(self) -> list[int]:
        """Order of component evaluations so that every output is computed
        after the inputs it feeds through from (greedy, at variable level), without
        the passes nothing needs (``_prune``)."""
        valid = [set() for _ in self.comps]          # valid output names per component
        feeds = {}                                   # (dst, input name) -> (src, output name)
        for si, so, di, dn in self.links:
            feeds[(di, self.comps[di].INPUTS[dn].name)] = (si, self.comps[si].OUTPUTS[so].name)

        def input_ready(ci, iname):
            src = feeds.get((ci, iname))
            return src is None or src[1] in valid[src[0]]

        order, fresh = [], []                        # the passes, and the outputs each makes valid
        total = sum(len(c.OUTPUTS) for c in self.comps)
        for _ in range(4 * len(self.comps)):
            progressed = False
            for ci, c in enumerate(self.comps):
                new = {o.name for o in c.OUTPUTS if o.name not in valid[ci]
                       and all(input_ready(ci, i) for i in c.FEEDTHROUGH.get(o.name, ()))}
                if new:
                    valid[ci] |= new
                    order.append(ci)
                    fresh.append(new)
                    progressed = True
            if sum(map(len, valid)) == total:
                return self._prune(order, fresh)
            if not progressed:
                break
        raise InputError(f"{self.spec.path}: algebraic loop through direct-feedthrough outputs")

    def _prune(self, order: list[int], fresh: list[set]) -> list[int]:
        """The greedy schedule without a component's pass whose newly valid outputs no component
        evaluated before that component's next pass reads (measured: the chassis' second of three
        passes made only its exhaust thrust valid, which nothing reads in between).  Its outputs
        become valid at the next pass instead, from the same inputs, so every output is the same
        number; an output not yet valid may still go stale to a neighbour in between, as in the
        greedy order, and is final after the component's last pass."""
        readers = {}                                 # (src comp, output name) -> destination comps
        for si, so, di, _dn in self.links:
            readers.setdefault((si, self.comps[si].OUTPUTS[so].name), set()).add(di)
        k = 0
        while k < len(order):
            ci = order[k]
            nxt = next((j for j in range(k + 1, len(order)) if order[j] == ci), None)
            between = set(order[k + 1:nxt]) if nxt is not None else set()
            if nxt is not None and not any(readers.get((ci, o), set()) & between for o in fresh[k]):
                fresh[nxt] |= fresh[k]
                del order[k], fresh[k]
                k = 0
                continue
            k += 1
        return order

    # -- evaluation -------------------------------------------------------------------
    def split(self, x):
        return [x[self.offsets[i]:self.offsets[i + 1]] for i in range(len(self.comps))]

    def evaluate(self, t, x):
        """Compute every output at (t, x); inputs are updated along the schedule.
        Repeated calls at the same point (solver events) reuse the last result."""
        key = x.tobytes() if isinstance(x, np.ndarray) else np.asarray(x, dtype=float).tobytes()
        if t == self._last_t and key == self._last_x:     # the same bytes: the same point (-0.0 and 0.0 recompute)
            return self._last_xs
        xs = self.split(x)
        comps, inputs, outputs, feeds = self.comps, self.inputs, self.outputs, self._feeds
        for ci in self.schedule:
            y = comps[ci].outputs(t, xs[ci], inputs[ci])
            outputs[ci] = y
            if feeds[ci]:
                yl = y.tolist()
                for so, di, dn in feeds[ci]:
                    inputs[di][dn] = yl[so]
        self._last_t, self._last_x, self._last_xs = t, key, xs
        return xs

    def invalidate(self):
        """Forget the cached evaluation (after a mode change or parameter edit)."""
        self._last_t = None

    def derivatives(self, t, x):
        xs = self.evaluate(t, x)
        return np.concatenate([c.derivatives(t, xi, u) for c, xi, u in zip(self.comps, xs, self.inputs)])

    def initial_state(self, t=0.0):
        """Declared start states, then each component's own initial state
        (static equilibrium) from the inputs that start values give; twice,
        so that equilibrium sees its neighbours' initial outputs."""
        x = np.concatenate([np.array([s.start for s in c.STATES], dtype=float) for c in self.comps])
        for _ in range(2):
            self.evaluate(t, x)
            x = np.concatenate([c.initial_state(t, u) for c, u in zip(self.comps, self.inputs)])
        self.evaluate(t, x)
        return x

    def signal_names(self):
        return [f"{n}.{v.name}" for n, c in zip(self.names, self.comps) for v in c.OUTPUTS]

    def comp(self, name):
        return self.comps[self.names.index(name)]

    def output(self, name: str) -> float:
        cname, var = name.split(".", 1)
        ci = self.names.index(cname)
        return float(self.outputs[ci][self.comps[ci].index(self.comps[ci].OUTPUTS)[var]])
