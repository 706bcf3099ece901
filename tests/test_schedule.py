"""The in-process system's evaluation order (topfuel.race.system.ComponentSystem._schedule):
the greedy order without the passes nothing reads gives the same run, bit for bit, for the
shipped system and every shipped variant (another tire, aerodynamics or clutch)."""
import numpy as np
import pytest

from topfuel.race.implementations import load_race_system, resolve_system, variant_names
from topfuel.race.reference import simulate_reference
from topfuel.race.system import ComponentSystem

SYSTEMS = [None] + variant_names()


def test_pruned_schedule_drops_the_chassis_unread_pass():
    sysm = ComponentSystem(load_race_system())
    names = [sysm.names[i] for i in sysm.schedule]
    assert names == ["Chassis", "Aerodynamics", "RearTire", "EngineClutch", "RearTire", "Chassis"]


@pytest.mark.parametrize("variant", SYSTEMS, ids=[v or "shipped" for v in SYSTEMS])
def test_pruned_schedule_gives_the_greedy_orders_run(monkeypatch, variant):
    ssd = None if variant is None else resolve_system(variant)
    pruned = simulate_reference(ssd, track_length=1000.0, rtol=1e-5, atol=1e-6, sample=None)
    monkeypatch.setattr(ComponentSystem, "_prune", lambda self, order, fresh: order)
    greedy_sys = ComponentSystem(load_race_system(ssd))
    assert [greedy_sys.names[i] for i in greedy_sys.schedule].count("Chassis") == 3
    greedy = simulate_reference(ssd, track_length=1000.0, rtol=1e-5, atol=1e-6, sample=None)
    a, b = pruned.signals, greedy.signals
    assert a.dtype == b.dtype and len(a) == len(b) > 100
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n
    assert pruned.timeslip.times_s == greedy.timeslip.times_s
    assert pruned.timeslip.trap_mph == greedy.timeslip.trap_mph
