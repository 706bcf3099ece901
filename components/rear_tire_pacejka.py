"""Rear tire whose traction follows a Pacejka "magic formula" (implementation "pacejka").

The baseline's traction ratio (thesis 5.3, Fig. 5.11) is piecewise linear in
the slip ratio s: (0, 0) -> (s_peak, mu_peak(v)) -> (1, 0.6 mu_peak(v)).
Here the shape is the magic formula (Pacejka & Bakker, SAE 870421; Pacejka,
*Tire and Vehicle Dynamics*, eq. 4.49)

    mu(s, v) = D(v) sin(C atan(B s - E (B s - atan(B s))))

* D(v) = traction_scale * mu_peak(v): the baseline's speed-dependent peak
  table (the quasi-static inverse), interpolated in the same way, so the
  peak value at every speed is preserved exactly (the formula's maximum is
  D for 1 < C < 2);
* B, C, E are one shape for all speeds (``fit_magic_formula``): C from the
  sliding traction, sin(C pi/2) = 0.6 (the baseline holds 60 % of the peak
  from s = 1 on; Pacejka's rule for C), then B and E by least squares
  (scipy) to the piecewise curve divided by its peak on 0 <= s <= 1, the
  range of the thesis' curves.  The fit is reproducible:
  ``fit_magic_formula()`` returns the constants below (a test checks it).

The formula is smooth: its maximum moves from s = 0.10 to s = 0.165 and it
is 0.89 of the peak at s = 0.10 (a piecewise-linear corner cannot be matched
by it); it is 0.54 of the peak at s = 0.05 (baseline 0.5), 0.69 at s = 1
(baseline 0.6) and falls towards 0.6 at large slip (0.62 at s = 4).  Everything else is the baseline's (inherited from
``rear_tire.RearTire``): slip definition 5.17 with its standstill
regularisation, radius 6.24, inertia 6.56-6.60, load 5.15-5.16, axle 3.29-3.30.
"""
from __future__ import annotations

import math

import numpy as np

from .base import P, interp_linear
from .rear_tire import MPH, TRACTION_SPEEDS_MPH, RearTire, traction_ratio

#: the magic formula for the thesis-5.3 curve (slip_peak 0.10, 60 % of the peak from
#: s = 1 on): C from the sliding ratio, B and E least squares on 0 <= s <= 1;
#: ``fit_magic_formula()`` reproduces them (to the 1e-6 they are rounded to)
MF_B, MF_C, MF_E = 7.138507, 1.590334, -1.097393
#: bounds on the fit error against the piecewise curve on 0 <= s <= 1, as fractions
#: of the peak (measured: RMS 0.0377, max 0.1137 at the corner s = 0.10)
FIT_RMS, FIT_MAX = 0.038, 0.114


def magic_formula(slip, B, C, E):
    """sin(C atan(B s - E (B s - atan(B s)))): the traction ratio divided by its peak D
    (``slip`` a float, or an array)."""
    if isinstance(slip, np.ndarray):
        bs = B * slip
        return np.sin(C * np.arctan(bs - E * (bs - np.arctan(bs))))
    bs = B * slip
    return math.sin(C * math.atan(bs - E * (bs - math.atan(bs))))


def sliding_shape_factor(ratio_sliding: float) -> float:
    """C from the sliding (large-slip) traction y_a as a fraction of the peak D:
    sin(C pi/2) = y_a/D, C = 2 - (2/pi) asin(y_a/D) (Pacejka, Tire and Vehicle
    Dynamics, section 4.3.2: C fixes the ratio of the asymptote to the peak)."""
    return 2.0 - 2.0 / math.pi * math.asin(ratio_sliding)


def fit_magic_formula(slip_peak: float = 0.10, ratio_at_one: float = 0.60, s_max: float = 1.0, n: int = 1001):
    """(B, C, E) of the magic formula for the baseline's piecewise-linear
    traction curve divided by its peak (``rear_tire.traction_ratio``).

    C is set by the sliding traction: the baseline holds ``ratio_at_one`` of
    the peak for s >= 1, so sin(C pi/2) = ratio_at_one (``sliding_shape_factor``;
    1 < C < 2, so the peak is D).  B and E (E <= 1, the formula's validity
    range) are fitted by least squares (scipy) on ``n`` evenly spaced slips in
    [0, s_max], the range of the thesis' curves.  Returns (B, C, E, rms, max)
    with the errors as fractions of the peak."""
    from scipy.optimize import least_squares

    s = np.linspace(0.0, s_max, n)
    ones = [1.0] * len(TRACTION_SPEEDS_MPH)
    target = np.array([traction_ratio(x, 0.0, ones, slip_peak, ratio_at_one) for x in s])
    C = sliding_shape_factor(ratio_at_one)
    fit = least_squares(lambda q: magic_formula(s, q[0], C, q[1]) - target, x0=[10.0, 0.0],
                        bounds=([0.0, -np.inf], [np.inf, 1.0]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    B, E = (float(v) for v in fit.x)
    err = magic_formula(s, B, C, E) - target
    return B, C, E, float(np.sqrt(np.mean(err * err))), float(np.max(np.abs(err)))


_FIT_SOURCE = ("computed: magic formula for the thesis 5.3 piecewise curve (slip_peak 0.10, 60% from s = 1 on): "
               "C from the sliding ratio, B and E least squares on 0 <= s <= 1, by rear_tire_pacejka.fit_magic_formula")
_DROPPED = ("slip_peak", "ratio_at_slip_one")


class RearTirePacejka(RearTire):
    implementation = "pacejka"
    description = ("Rear tires, wheels, axle and drive-train rotation; magic-formula traction fitted to "
                   "the thesis' curves, variable radius, stiffness and inertia")

    PARAMETERS = tuple(v for v in RearTire.PARAMETERS if v.name not in _DROPPED) + (
        P("mf_B", "1", MF_B, "magic formula stiffness factor B", _FIT_SOURCE, positive=True),
        P("mf_C", "1", MF_C, "magic formula shape factor C (1 < C < 2: the peak equals D, sin(C pi/2) the sliding ratio)",
          _FIT_SOURCE, min=1.0, max=2.0),
        P("mf_E", "1", MF_E, "magic formula curvature factor E", _FIT_SOURCE, max=1.0),
    )

    @classmethod
    def from_baseline(cls, values: dict) -> dict[str, tuple[float, str]]:
        """mf_B, mf_C, mf_E fitted to the baseline's curve shape (its slip_peak and
        ratio_at_slip_one in ``values``), for ``fmus.ssp.update_variants``."""
        decl = {v.name: v.start for v in RearTire.PARAMETERS}
        sp = values.get("slip_peak", decl["slip_peak"])
        r1 = values.get("ratio_at_slip_one", decl["ratio_at_slip_one"])
        if (sp, r1) == (decl["slip_peak"], decl["ratio_at_slip_one"]):
            (B, C, E), src = (MF_B, MF_C, MF_E), _FIT_SOURCE     # the cached fit (a test re-fits it)
        else:
            B, C, E = fit_magic_formula(sp, r1)[:3]
            src = _FIT_SOURCE.replace("(slip_peak 0.10, 60% from", f"(slip_peak {sp:g}, {100 * r1:g}% from")
        return {"mf_B": (B, src), "mf_C": (C, src), "mf_E": (E, src)}

    def setup(self):
        p = self.p
        self._D = tuple(getattr(p, f"mu_peak_{v}") * p.traction_scale for v in TRACTION_SPEEDS_MPH)

    def traction_ratio(self, slip, speed):
        """mu(s, v) = D(v) MF(s): odd in s, D interpolated as the baseline's peak."""
        D = interp_linear(abs(speed) / MPH, TRACTION_SPEEDS_MPH, self._D)
        return D * magic_formula(float(slip), self.p.mf_B, self.p.mf_C, self.p.mf_E)
