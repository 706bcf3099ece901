"""Benchmark: each alternative implementation's time slip beside the baseline's.

Runs the shipped 2004 race by FMI co-simulation (``topfuel.orchestrator.run.simulate``,
default master options: Gauss-Seidel, first-order hold, 10 ms step, 1 ms launch
step for 0.3 s) once with the baseline FMUs and once per alternative
(``use={"RearTire": "transient"}`` etc., each with its own parameter set), and prints

* the time slip (60/330/660/1000/1320 ft, 660 ft and finish traps, peak engine hp,
  tire spin) of each, and its difference from the baseline;
* diagnostics for the physical discussion: clutch lock-up distance, front lift,
  slip ratio to 60 ft and after it, engine speed and clutch capacity while the
  clutch slips, and the largest drag/down-force difference along the run.

Usage: python benchmarks/alternatives.py
"""
import numpy as np

from topfuel.components import REGISTRY
from topfuel.orchestrator.run import simulate
from topfuel.race import STAGE_FT

MARKS = ("60", "330", "660", "1000", "1320")
RPM = np.pi / 30.0


def _row(ts):
    return ([ts.times_s[k] for k in MARKS] + [ts.trap_mph["660"], ts.trap_mph["1320"], ts.peak_engine_hp])


def _diagnostics(res):
    s = res.signals
    t, d = s["time"], s["Chassis.distance"] - STAGE_FT
    slip = s["RearTire.slip"]
    locked = s["EngineClutch.locked"] > 0.5
    to60 = (d >= 0.0) & (d <= 60.0)
    after60 = d > 60.0
    slipping = ~locked & (t > 0.0)
    return {
        "lock ft": res.timeslip.clutch_lock_ft,
        "lift in": res.timeslip.max_front_lift_in,
        "slip 0-60": float(np.mean(slip[to60])),
        "slip max>60": float(np.max(slip[after60])),
        "rpm slipping": float(np.mean(s["EngineClutch.engine_speed"][slipping]) / RPM),
        "cap slipping": float(np.mean(s["EngineClutch.clutch_capacity"][slipping])),
        "wall s": res.wall_time,
    }


def main():
    simulate()                                    # warm the FMU cache and imports
    runs = {"baseline": simulate()}
    for iface, impl in REGISTRY:
        if impl != "baseline":
            runs[f"{iface}={impl}"] = simulate(use={iface: impl})
    base = runs["baseline"]
    heads = [f"{k} ft" for k in MARKS] + ["660 mph", "1320 mph", "peak hp"]
    print("2004 race, FMI co-simulation, topfuel run defaults (gauss-seidel, hold 1, 10 ms, launch 1 ms for 0.3 s)")
    print(f"{'implementation':<24}" + "".join(f"{h:>10}" for h in heads) + f"{'tire spin':>10}")
    for name, r in runs.items():
        ts = r.timeslip
        vals = _row(ts)
        print(f"{name:<24}" + "".join(f"{v:10.3f}" if i < 5 else f"{v:10.2f}" if i < 7 else f"{v:10,.0f}"
                                     for i, v in enumerate(vals)) + f"{'YES' if ts.tire_spin else 'no':>10}")
        if r is not base:
            dv = [a - b for a, b in zip(vals, _row(base.timeslip))]
            print(f"{'  - baseline':<24}" + "".join(f"{v * 1e3:+8.1f}ms" if i < 5 else f"{v:+10.2f}" if i < 7
                                                   else f"{v:+10,.0f}" for i, v in enumerate(dv)))
        for p in ts.problems:
            print(f"  problem: {p}")
    print()
    diag = {n: _diagnostics(r) for n, r in runs.items()}
    keys = list(next(iter(diag.values())))
    print(f"{'diagnostics':<24}" + "".join(f"{k:>13}" for k in keys))
    for n, dg in diag.items():
        print(f"{n:<24}" + "".join(f"{dg[k]:13.4f}" if "slip" in k and "ping" not in k else f"{dg[k]:13.2f}"
                                   if dg[k] is not None else f"{'--':>13}" for k in keys))
    # the lumped aerodynamics against the baseline's along the same run (force differences)
    b, l = base.signals, runs["Aerodynamics=lumped"].signals
    n = min(len(b), len(l))
    for sig in ("drag", "downforce", "moment"):
        key = f"Aerodynamics.{sig}"
        print(f"lumped aero: max |{sig} - baseline| along the run = "
              f"{np.max(np.abs(l[key][:n] - b[key][:n])):.3g} (baseline max {np.max(np.abs(b[key])):.4g})")


if __name__ == "__main__":
    main()
