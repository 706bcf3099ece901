"""A Chassis whose integration fails mid-run, for the "FMU step fails" tests.

The same interface as the shipped Chassis plus one parameter, ``fail_at``:
from that time on its derivatives are NaN, so its FMU discards the step
(the wrapper refuses a non-finite state) and the run must stop there with
one clear error, keeping the results computed before.
"""
import math

import numpy as np

from topfuel.components.base import P
from topfuel.components.chassis import Chassis


class FaultyChassis(Chassis):
    PARAMETERS = Chassis.PARAMETERS + (
        P("fail_at", "s", 2.005, "time from which the derivatives are NaN", "test", positive=True),
    )

    def derivatives(self, t, x, u):
        if t >= self.p.fail_at:
            return np.full(len(self.STATES), math.nan)
        return super().derivatives(t, x, u)
