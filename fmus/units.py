"""Unit definitions for modelDescription.xml and the SSP files, from
``topfuel.components.base.UNITS`` (value_SI = factor * value)."""
from __future__ import annotations

from ..components.base import UNITS

#: SI base-unit attribute names shared by FMI 2.0 ``BaseUnit`` and SSP ``ssc:BaseUnit``
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def rate_unit(unit: str) -> str:
    """Name of ``unit`` per second: ft -> ft/s, ft/s -> ft/s2, 1 -> 1/s, lbf -> lbf/s."""
    if unit == "1":
        return "1/s"
    if unit + "/s" in UNITS:
        return unit + "/s"
    if unit.endswith("/s") and unit + "2" in UNITS:
        return unit + "2"
    return unit + "/s"


def definition(unit: str) -> tuple[float, dict[str, int]]:
    """(factor, exponents) of a declared unit or of the rate of one."""
    if unit in UNITS:
        return UNITS[unit]
    for base in UNITS:
        if rate_unit(base) == unit:
            factor, exps = UNITS[base]
            exps = dict(exps)
            exps["s"] = exps.get("s", 0) - 1
            return factor, {k: v for k, v in exps.items() if v}
    raise KeyError(f"unit {unit!r} is not in components.base.UNITS")


def base_unit_attrib(unit: str) -> dict[str, str]:
    """Attributes of the BaseUnit element of ``unit`` (zero exponents and factor 1 omitted)."""
    factor, exps = definition(unit)
    attrib = {k: str(exps[k]) for k in BASE_UNITS if exps.get(k)}
    if factor != 1.0:
        attrib["factor"] = repr(float(factor))
    return attrib
