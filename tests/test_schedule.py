"""The in-process system's evaluation order (topfuel.race.system.ComponentSystem._schedule):
the greedy order without the passes nothing reads gives the same run, bit for bit."""
import numpy as np

from topfuel.race.implementations import load_race_system
from topfuel.race.reference import simulate_reference
from topfuel.race.system import ComponentSystem


def test_pruned_schedule_drops_the_chassis_unread_pass():
    sysm = ComponentSystem(load_race_system())
    names = [sysm.names[i] for i in sysm.schedule]
    assert names == ["Chassis", "Aerodynamics", "RearTire", "EngineClutch", "RearTire", "Chassis"]


def test_pruned_schedule_gives_the_greedy_orders_run(monkeypatch):
    pruned = simulate_reference(None, track_length=1000.0, rtol=1e-5, atol=1e-6, sample=None)
    monkeypatch.setattr(ComponentSystem, "_prune", lambda self, order, fresh: order)
    greedy_sys = ComponentSystem(load_race_system())
    assert [greedy_sys.names[i] for i in greedy_sys.schedule].count("Chassis") == 3
    greedy = simulate_reference(None, track_length=1000.0, rtol=1e-5, atol=1e-6, sample=None)
    a, b = pruned.signals, greedy.signals
    assert a.dtype == b.dtype and len(a) == len(b) > 100
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n
    assert pruned.timeslip.times_s == greedy.timeslip.times_s
    assert pruned.timeslip.trap_mph == greedy.timeslip.trap_mph
