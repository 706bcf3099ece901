"""Lumped whole-car aerodynamics (implementation "lumped").

Instead of five elements (rear wing, front wing, front and rear tires,
chassis; thesis ch. 4), the car has one drag area and one down-force area
and a centre of pressure:

    drag      D = 1/2 rho CdA v|v|           (acts rearwards at height z_cp)
    downforce L = 1/2 rho ClA v|v|           (acts downwards at x_cp)
    moment    M = -x_cp L + z_cp D           about the rear axle, nose-up positive

(the baseline's sign conventions, eq. 4.3).  The default CdA, ClA, x_cp and
z_cp are derived from the baseline (``lumped_from_baseline``): its totals at a
reference speed divided by 1/2 rho v^2, x_cp the down-force-weighted and
z_cp the drag-weighted mean of the element positions, so that D, L and M
equal the baseline's.  Every baseline force is a k v^2 law (eqs. 4.1-4.2),
so the equality holds at every speed, not only at the reference speed.

Per-element outputs (same interface as the baseline): the lumped model has
no elements, so each element's force is the total apportioned by a fixed
share (``drag_share_*``, ``downforce_share_*``, each group summing to one),
the element's share of the baseline at the reference speed.  They are
reporting signals only (the system connects just the totals to the chassis).
What is lost: the wing study's separate lift factors (thesis 7.2) and any
element-by-element change; a wing change must be re-lumped.
"""
from __future__ import annotations

import numpy as np

from .aerodynamics import ELEMENTS, Aerodynamics
from .base import Component, P

MPH = 5280.0 / 3600.0
#: reference speed [mph] at which the baseline is lumped (about the 2004 race's trap speed)
REFERENCE_MPH = 330.0

_OUT = {v.name: i for i, v in enumerate(Aerodynamics.OUTPUTS)}
#: elements with an x position parameter x_<element> (the rear tires sit at the axle, x = 0)
_PLACED = ("rear_wing", "front_wing", "front_tires", "chassis")


def lumped_from_baseline(params: dict | None = None, speed_mph: float = REFERENCE_MPH) -> dict[str, float]:
    """Lumped parameters equivalent to the baseline ``Aerodynamics(**params)``
    at ``speed_mph``: CdA, ClA [ft^2] from its totals, the centre of pressure
    from its moment split by element, and the per-element shares."""
    params = dict(params or {})
    base = Aerodynamics(**params)
    rho = base.p.air_density
    v = speed_mph * MPH
    y = base.outputs(0.0, np.zeros(0), np.array([v]))
    q = 0.5 * rho * v * v
    D, L, M = y[_OUT["drag"]], y[_OUT["downforce"]], y[_OUT["moment"]]
    # centre of pressure: the same car with every element moved onto the axle's vertical
    # (x = 0) has the moment of the drag alone, sum z_i D_i = z_cp D (eq. 4.3); then x_cp from M
    flat = Aerodynamics(**{**params, **{f"x_{el}": 0.0 for el in _PLACED}})
    Mz = flat.outputs(0.0, np.zeros(0), np.array([v]))[_OUT["moment"]]
    z_cp = Mz / D
    x_cp = (z_cp * D - M) / L
    out = {"air_density": rho, "drag_area": D / q, "lift_area": L / q, "x_cp": x_cp, "z_cp": z_cp}
    for el in ELEMENTS:
        out[f"drag_share_{el}"] = y[_OUT[f"drag_{el}"]] / D
        out[f"downforce_share_{el}"] = y[_OUT[f"downforce_{el}"]] / L
    return {k: float(val) + 0.0 for k, val in out.items()}   # + 0.0: no negative zero


_D = lumped_from_baseline()
_SRC = (f"computed: baseline Aerodynamics (thesis eqs. 4.10-4.22, ssp/parameters/Aerodynamics.ssv) at "
        f"{REFERENCE_MPH:g} mph by aerodynamics_lumped.lumped_from_baseline")
_AIR = next(v for v in Aerodynamics.PARAMETERS if v.name == "air_density")


class AerodynamicsLumped(Component):
    name = "Aerodynamics"
    implementation = "lumped"
    description = "Whole-car drag and down-force areas with one centre of pressure (lumped aerodynamics)"
    integrator = "rk4"

    PARAMETERS = (
        _AIR,
        P("drag_area", "ft2", _D["drag_area"], "whole-car drag area CdA (D = 1/2 rho CdA v^2)", _SRC, min=0.0),
        P("lift_area", "ft2", _D["lift_area"], "whole-car down-force area ClA (L = 1/2 rho ClA v^2, downwards)", _SRC),
        P("x_cp", "ft", _D["x_cp"], "down-force centre of pressure ahead of the rear axle", _SRC),
        P("z_cp", "ft", _D["z_cp"], "drag centre of pressure above the rear axle", _SRC),
        *(P(f"drag_share_{el}", "1", _D[f"drag_share_{el}"], f"share of the drag reported as {el.replace('_', ' ')} drag", _SRC)
          for el in ELEMENTS),
        *(P(f"downforce_share_{el}", "1", _D[f"downforce_share_{el}"],
            f"share of the down-force reported as {el.replace('_', ' ')} down-force", _SRC) for el in ELEMENTS),
    )
    INPUTS = Aerodynamics.INPUTS
    OUTPUTS = Aerodynamics.OUTPUTS
    FEEDTHROUGH = Aerodynamics.FEEDTHROUGH

    @classmethod
    def from_baseline(cls, values: dict) -> dict[str, tuple[float, str]]:
        """Parameters derived from the baseline's values (``fmus.ssp.update_variants``)."""
        return {k: (v, _SRC) for k, v in lumped_from_baseline(values).items() if k != "air_density"}

    def check_parameters(self):
        from ..errors import InputError
        for group in ("drag_share", "downforce_share"):
            total = sum(getattr(self.p, f"{group}_{el}") for el in ELEMENTS)
            if abs(total - 1.0) > 1e-6:
                raise InputError(f"parameters {self.name}.{group}_*: the shares sum to {total:.9g}, not 1")

    def setup(self):
        p = self.p
        q = 0.5 * p.air_density
        self._kd, self._kl = q * p.drag_area, q * p.lift_area
        self._km = -p.x_cp * self._kl + p.z_cp * self._kd
        self._sd = [getattr(p, f"drag_share_{el}") for el in ELEMENTS]
        self._sl = [getattr(p, f"downforce_share_{el}") for el in ELEMENTS]

    def outputs(self, t, x, u):
        v = float(u[0])
        v2 = v * abs(v)
        D, L = self._kd * v2, self._kl * v2
        d, l = [D * s for s in self._sd], [L * s for s in self._sl]
        return np.array([D, L, self._km * v2, d[0], l[0], d[1], l[1], d[2], l[2], d[3], l[3]])
