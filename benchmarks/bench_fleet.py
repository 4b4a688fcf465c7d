"""Speed of a fleet of coil units on dask (``incipient.fleet``), fault estimation only, end to end from data
files: each unit's data read column by column from Parquet (the model's four columns), estimated, its
history part and state written, the fleet summary written.

How it measures (on this machine, LocalCluster worker processes of one thread each):

- A compute-bound fleet of ``--units`` units x ``--days`` days, one data file each (default 8 x 182.5 days
  = 4 unit-years; 1,000 unit-years are not written to disk: the rate is per unit-year and is extrapolated),
  simulated with ``incipient.fleet.simulate_fleet`` (shared D1 model, fitted as ``incipient fit`` fits: its
  units evaluate the validity rule per sample and carry the band).  It is updated into a fresh fleet
  directory with 2 workers and with 1 worker, ``--repeat`` times each; the best run of each is kept (the
  least disturbed by other load).
- ``unit_years_per_minute``: unit-years of data / minutes of the run's task phase (first task submitted to
  last outcome), 2 workers.  ``unit_years_per_minute_end_to_end`` also counts the cluster's start and the
  workers' preparation (once per run) and the summary.  ``minutes_for_1000_unit_years`` extrapolates the
  task-phase rate and adds one start-up.
- ``samples_per_s``: the same rate in samples (10-s samples: a unit-year is 3.15 M of them; a 1-minute
  trend log's unit-year has 0.53 M).
- ``unit_years_per_minute_1_minute_data`` (and ``samples_per_s_1_minute_data``,
  ``minutes_for_1000_unit_years_1_minute_data``, ``seconds_per_unit_year_in_update_1_minute_data``): the same
  measurement, 2 workers, on a second compute-bound fleet sampled as a building trend log is, every minute
  (``--trend-units`` x ``--trend-days``, default 8 x 365 = 8 unit-years; ``fleet simulate --sample-time 60``:
  the plant simulated at 10 s, every sixth row kept, the shared model fitted on data sampled the same way).
  A unit-year is then 0.53 M samples.  ``unit_years_per_minute`` stays the figure at the paper's 10 s.
- ``scaling_1_to_2_workers``: task-phase time with 1 worker / with 2 (best runs of each); the runs alternate,
  2 workers then 1, ``--repeat`` times, and ``scaling_1_to_2_workers_per_pair`` gives each pair's ratio.
- ``unit_years_per_minute_without_trust`` (and ``seconds_per_unit_year_in_update_without_trust``): the same
  fleet with the model's confidences saved without its trust record (no validity rule, no band), 2 workers:
  what the validity rule costs.
- ``overhead_fraction``: 1 - (time spent inside unit updates, summed over the units) / (workers x task-phase
  time): scheduling, transfer and idle workers against compute.  Also for a fleet of ``--small-units``
  one-day units (batched into tasks of about a second): ``overhead_fraction_small_units``.
- ``worker_peak_mb``: the largest peak resident memory of a worker process at the end of a run
  (``worker_peak_mb_small_units``: of the one-day fleet's workers);
  ``worker_startup_s``: a worker's preparation (imports, the monitor's first update, kernels loaded from
  numba's cache: ``kernels_compiled`` counts kernels compiled instead, expected 0), and
  ``worker_process_start_s`` the age of the worker process when its preparation began.

- ``cpu_steal_fraction``: the share of the machine's CPU time taken by the hypervisor while the runs were
  timed (``steal`` in ``/proc/stat``; None where there is none to read).  On a virtual machine whose other
  guests are busy the two workers do not get two whole cores: that day's scaling and rates then say more
  about the neighbours than about the code.

The last stdout line is a JSON object with these keys.

    python benchmarks/bench_fleet.py [--units 8] [--days 182.5] [--small-units 120] [--repeat 2]
                                     [--trend-units 8] [--trend-days 365]
"""

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from incipient.fleet import simulate_fleet, update_fleet

YEAR_S = 365 * 86_400.0
SAMPLE_S = 10.0
TREND_SAMPLE_S = 60.0
TARGET_UNIT_YEARS_PER_MINUTE = 200.0
TARGET_SCALING = 1.8


def _run(manifest, root, workers, repeat):
    best = None
    for k in range(repeat):
        out = root / f"fleet-w{workers}-{k}"
        r = update_fleet(manifest, out, workers=workers)
        if r.failed:
            raise RuntimeError(f"units failed: {[(o.unit, o.error) for o in r.failed]}")
        if best is None or r.run["timing"]["run_s"] < best.run["timing"]["run_s"]:
            best = r
        shutil.rmtree(out)
    return best


def _run_pairs(manifest, root, repeat):
    """``repeat`` pairs of runs, 2 workers then 1 worker, so that the two sizes see the same hour of a machine
    whose speed drifts; (best 2-worker run, best 1-worker run, each pair's 1-worker / 2-worker time)."""
    best = {1: None, 2: None}
    ratios = []
    for k in range(repeat):
        pair = {}
        for workers in (2, 1):
            pair[workers] = _run(manifest, root, workers, 1)
            if best[workers] is None or pair[workers].run["timing"]["run_s"] < best[workers].run["timing"]["run_s"]:
                best[workers] = pair[workers]
        ratios.append(pair[1].run["timing"]["run_s"] / pair[2].run["timing"]["run_s"])
    return best[2], best[1], ratios


def _without_trust(manifest, root):
    """The manifest with its models saved again without their trust record (the same confidences)."""
    from incipient.fleet import FleetManifest
    from incipient.models import FuzzyRelationalModel

    m = FleetManifest.load(manifest)
    plain = {}
    for u in m:
        if u.model not in plain:
            model = FuzzyRelationalModel.load(u.model)
            plain[u.model] = str(model.save(root / f"plain-{len(plain)}.npz",
                                            extra={"config": model.saved_extra_["config"]}))
    lines = []
    for u in m:
        data = ", ".join(f'"{d}"' for d in u.data)
        lines += ["[[units]]", f'id = "{u.id}"', f'data = [{data}]', f'model = "{plain[u.model]}"', ""]
    path = root / "plain.toml"
    path.write_text("\n".join(lines))
    return path


def _trend_figures(run, startup):
    """The 1-minute fleet's figures (2 workers): unit-years per minute of the task phase, and the rest."""
    rows = sum(o.rows_added for o in run.outcomes)
    unit_years = rows * TREND_SAMPLE_S / YEAR_S
    t = run.run["timing"]
    rate = unit_years / (t["run_s"] / 60.0)
    return {"unit_years_per_minute_1_minute_data": rate,
            "samples_per_s_1_minute_data": rows / t["run_s"],
            "seconds_per_unit_year_in_update_1_minute_data": t["compute_s"] / unit_years,
            "minutes_for_1000_unit_years_1_minute_data": 1000.0 / rate + startup / 60.0,
            "unit_years_measured_1_minute_data": unit_years,
            "run_s_2_workers_1_minute_data": t["run_s"],
            "overhead_fraction_1_minute_data": t["overhead_fraction"],
            "worker_peak_mb_1_minute_data": run.run["worker_peak_mb"],
            "target_met_1_minute_data": rate >= TARGET_UNIT_YEARS_PER_MINUTE}


def _cpu_times():
    """(steal, total) jiffies of the whole machine from /proc/stat, or None where it cannot be read."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    if len(fields) < 8:
        return None
    return fields[7], sum(fields[:8])  # user nice system idle iowait irq softirq steal


def _steal_fraction(before, after):
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--units", type=int, default=8)
    ap.add_argument("--days", type=float, default=182.5)
    ap.add_argument("--small-units", type=int, default=120)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--trend-units", type=int, default=8, help="units of the 1-minute fleet (0: none)")
    ap.add_argument("--trend-days", type=float, default=365.0)
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench_fleet_"))
    load0 = os.getloadavg()
    print(f"simulating {args.units} units x {args.days:g} days and {args.small_units} units x 1 day in {root} ...",
          flush=True)
    t0 = time.perf_counter()
    big = simulate_fleet(root / "big", args.units, args.days, seed=1, models="shared")
    small = simulate_fleet(root / "small", args.small_units, 1, seed=2, models="shared")
    trend = (simulate_fleet(root / "trend", args.trend_units, args.trend_days, seed=3, models="shared",
                            sample_time_s=TREND_SAMPLE_S) if args.trend_units > 0 else None)
    print(f"  simulated in {time.perf_counter() - t0:.0f} s", flush=True)

    cpu0 = _cpu_times()
    r2, r1, pair_ratios = _run_pairs(big.manifest, root, args.repeat)
    rs = _run(small.manifest, root, 2, 1)
    rp = _run(_without_trust(big.manifest, root), root, 2, args.repeat)
    rt = _run(trend.manifest, root, 2, args.repeat) if trend is not None else None
    steal = _steal_fraction(cpu0, _cpu_times())
    rows = sum(o.rows_added for o in r2.outcomes)
    unit_years = rows * SAMPLE_S / YEAR_S
    t2, t1, ts = r2.run["timing"], r1.run["timing"], rs.run["timing"]
    rate = unit_years / (t2["run_s"] / 60.0)
    rate_e2e = unit_years / (t2["total_s"] / 60.0)
    startup = t2["total_s"] - t2["run_s"]
    warm = [w for w in r2.run["workers"] if "warm_s" in w]
    out = {
        "unit_years_per_minute": rate,
        "unit_years_per_minute_end_to_end": rate_e2e,
        "samples_per_s": rows / t2["run_s"],
        "unit_years_per_minute_without_trust": unit_years / (rp.run["timing"]["run_s"] / 60.0),
        "seconds_per_unit_year_in_update_without_trust": rp.run["timing"]["compute_s"] / unit_years,
        "minutes_for_1000_unit_years": 1000.0 / rate + startup / 60.0,
        "scaling_1_to_2_workers": t1["run_s"] / t2["run_s"],
        "scaling_1_to_2_workers_per_pair": pair_ratios,
        "overhead_fraction": t2["overhead_fraction"],
        "overhead_fraction_small_units": ts["overhead_fraction"],
        "worker_peak_mb": max(r.run["worker_peak_mb"] for r in (r1, r2, rs)),
        "worker_peak_mb_small_units": rs.run["worker_peak_mb"],
        "worker_startup_s": max(w["warm_s"] for w in warm),
        "worker_process_start_s": max(w["process_age_s"] for w in warm),
        "kernels_compiled": sum(w["kernels_compiled"] for w in warm),
        "kernels_loaded": sum(w["kernels_loaded"] for w in warm),
        "unit_years_measured": unit_years,
        "units": args.units, "days_per_unit": args.days,
        "run_s_2_workers": t2["run_s"], "run_s_1_worker": t1["run_s"], "total_s_2_workers": t2["total_s"],
        "cluster_start_s": t2["cluster_start_s"], "warm_s": t2["warm_s"],
        "seconds_per_unit_year_in_update": t2["compute_s"] / unit_years,
        "small_units": args.small_units, "small_tasks": rs.run["tasks"], "small_run_s": ts["run_s"],
        "small_seconds_per_unit_day": ts["compute_s"] / args.small_units,
        "targets_met": {"unit_years_per_minute": rate >= TARGET_UNIT_YEARS_PER_MINUTE,
                        "scaling_1_to_2_workers": t1["run_s"] / t2["run_s"] >= TARGET_SCALING},
        **(_trend_figures(rt, startup) if rt is not None else {}),
        "load_average_before": load0[0], "load_average_after": os.getloadavg()[0], "cpu_steal_fraction": steal,
        "cpu_count": os.cpu_count(),
    }
    print(f"{unit_years:.2f} unit-years: {t2['run_s']:.2f} s on 2 workers, {t1['run_s']:.2f} s on 1 "
          f"(scaling {out['scaling_1_to_2_workers']:.2f}); {rate:.1f} unit-years/min in the task phase, "
          f"{rate_e2e:.1f} end to end (start-up {startup:.1f} s)")
    print(f"  without the trust record (no validity rule, no band): "
          f"{out['unit_years_per_minute_without_trust']:.1f} unit-years/min, "
          f"{out['seconds_per_unit_year_in_update_without_trust']:.2f} s per unit-year in the updates")
    print(f"  inside the unit updates: {out['seconds_per_unit_year_in_update']:.2f} s per unit-year; overhead "
          f"{100 * out['overhead_fraction']:.1f} % (compute-bound), {100 * out['overhead_fraction_small_units']:.1f} % "
          f"({args.small_units} one-day units in {rs.run['tasks']} tasks, "
          f"{1e3 * out['small_seconds_per_unit_day']:.0f} ms per unit-day)")
    print(f"  workers: start-up {out['worker_startup_s']:.2f} s (process {out['worker_process_start_s']:.2f} s old), "
          f"kernels compiled {out['kernels_compiled']}, loaded {out['kernels_loaded']}; peak {out['worker_peak_mb']:.0f} MB "
          f"({out['worker_peak_mb_small_units']:.0f} MB with one-day units)")
    if rt is not None:
        print(f"  1-minute data ({args.trend_units} units x {args.trend_days:g} days): "
              f"{out['unit_years_per_minute_1_minute_data']:.1f} unit-years/min on 2 workers "
              f"({out['samples_per_s_1_minute_data'] / 1e6:.2f} M samples/s, "
              f"{out['seconds_per_unit_year_in_update_1_minute_data']:.2f} s per unit-year in the updates); "
              f"1,000 unit-years would take {out['minutes_for_1000_unit_years_1_minute_data']:.1f} min")
    print(f"  1,000 unit-years (10-s data) would take {out['minutes_for_1000_unit_years']:.1f} min "
          f"(target <= 5 min, i.e. >= {TARGET_UNIT_YEARS_PER_MINUTE:g} unit-years/min); load average "
          f"{load0[0]:.2f} before, {out['load_average_after']:.2f} after"
          + (f"; {100 * steal:.1f} % of the CPU time taken by the hypervisor" if steal is not None else ""))
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
