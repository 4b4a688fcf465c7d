"""Throughput of the cooling-coil simulator: two simulated years of D1 with fouling, 10 s records, 2 s
internal steps, one core.  The last stdout line is a JSON object with simulated_days_per_s.

    python benchmarks/bench_coil.py
"""

import json
import time

import numba

from incipient.plants.coil import CoilFaults, CoolingCoilSubsystem, FoulingFault
from incipient.units import DAY_S


def main():
    numba.set_num_threads(1)
    sub = CoolingCoilSubsystem("D1")
    faults = CoilFaults(fouling=FoulingFault())
    sub.simulate(DAY_S, faults=faults, seed=0)  # compile / load the cache
    days = 730
    t0 = time.perf_counter()
    rec = sub.simulate(days * DAY_S, faults=faults, seed=0)
    total = time.perf_counter() - t0
    print(f"D1, {days} days with fouling ({len(rec):,} records, {sub.substeps} internal steps each): "
          f"{total:.1f} s, {days / total:.1f} simulated days/s")
    print(json.dumps({"simulated_days_per_s": days / total, "seconds_two_years": total,
                      "internal_step_s": sub.internal_step_s, "output_step_s": sub.output_step_s}))


if __name__ == "__main__":
    main()
