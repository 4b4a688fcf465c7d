"""Speed of the fault monitor on the cooling coil (FRM of Eq. 25, 525 rules, 10 s samples).

Measures, on this machine:

- ``update_call_overhead_us``: one estimator update per sample (a streaming caller), median per call;
  also ``monitor_update_call_us`` for the same through :meth:`FaultMonitor.update` with a dict table;
- ``daily_update_ms``: one coil unit-day (8,640 samples), fault estimation only, in process, median;
- ``daily_update_ms_online``: a day that holds a whole MI stage (OLFES), in process, median;
- ``cli_update_s``: one ``incipient monitor update`` process for one day, start-up included, median of 3;
- ``year_update_s``, ``year_update_peak_mb``: one coil unit-year (3.15 M rows, all the simulator's columns in
  a Parquet file) in one ``incipient monitor update`` process, history and estimates (CSV) written; peak
  resident memory of that process.

The last stdout line is a JSON object with these keys.

    python benchmarks/bench_monitor.py [--days-year 365]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from incipient.io import load_config
from incipient.learning import OnlineLearning, Schedule
from incipient.monitor import FaultMonitor, MonitorSpec
from incipient.plants.coil import AirFlowSchedule, CoilFaults, CoolingCoilSubsystem, FoulingFault

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DAY = 86_400.0
ROWS = 8640


def _median_time(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


#: runs the CLI in a child that reports its own peak resident memory (VmHWM) on exit: the rusage of a
#: child started from this large process would count this process's memory at the fork
_CHILD = ("import atexit, sys\n"
          "def _peak():\n"
          "    kb = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
          "    print('PEAK_KB', kb, file=sys.stderr)\n"
          "atexit.register(_peak)\n"
          "sys.argv = ['incipient', *sys.argv[1:]]\n"
          "from incipient.cli import main\n"
          "main()\n")


def _run_child(args):
    """(wall seconds, peak resident MB) of one CLI process."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _CHILD, *map(str, args)], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"incipient {' '.join(map(str, args))} failed: {r.stderr}")
    peak = [line.split()[1] for line in r.stderr.splitlines() if line.startswith("PEAK_KB")]
    return wall, float(peak[-1]) / 1024.0 if peak else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--days-year", type=int, default=365, help="days in the long record (default a year)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_monitor_"))
    cfg = load_config(EXAMPLES / "coil_model.toml")
    sub = CoolingCoilSubsystem("D1")
    train = sub.simulate(28 * DAY, air_flow=AirFlowSchedule(0.6, 1.05), seed=11).to_dataframe()
    model = cfg.model().fit({c: train[c].to_numpy() for c in ("t_ao_degc", "u_v", "m_air_desired_kg_s")})
    model_path = model.save(tmp / "coil.npz", extra={"config": cfg.raw})
    print(f"simulating {args.days_year} days of D1 with fouling ...", flush=True)
    rec = sub.simulate(args.days_year * DAY, faults=CoilFaults(fouling=FoulingFault()), seed=5)
    rec.save(tmp / "year.parquet")
    df = rec.to_dataframe()
    cols = ["t_s", "t_ao_degc", "u_v", "m_air_desired_kg_s"]
    day1 = {c: df[c].to_numpy()[:ROWS] for c in cols}
    day2 = {c: df[c].to_numpy()[ROWS : 2 * ROWS] for c in cols}

    # --- one sample per call
    est = cfg.estimator(model)
    y, exog = cfg.arrays(df.iloc[: 2 * ROWS], model)
    st = est.initial_state(y[0], exog[0])
    for k in range(2000):
        _, st = est.update(y[k : k + 1], exog[k : k + 1], st)
    n = 20_000
    t0 = time.perf_counter()
    for k in range(n):
        _, st = est.update(y[k % ROWS : k % ROWS + 1], exog[k % ROWS : k % ROWS + 1], st)
    per_call_us = (time.perf_counter() - t0) / n * 1e6

    fe = FaultMonitor(MonitorSpec.fe_only(cfg.estimator(model)))
    _, s1 = fe.update(day1, fe.start())
    rows = [{c: day2[c][k : k + 1] for c in cols} for k in range(5000)]
    s = s1
    t0 = time.perf_counter()
    for r in rows:
        _, s = fe.update(r, s)
    monitor_call_us = (time.perf_counter() - t0) / len(rows) * 1e6

    # --- a day in process
    daily_ms = 1e3 * _median_time(lambda: fe.update(day2, s1), 30)
    ol = FaultMonitor(MonitorSpec(OnlineLearning(cfg.estimator(model), schedule=Schedule(DAY, 14 * DAY))))
    s0 = ol.start()  # the first day is an MI stage
    daily_online_ms = 1e3 * _median_time(lambda: ol.update(day1, s0), 5)

    # --- one CLI process per day
    for k in range(4):
        df.iloc[k * ROWS : (k + 1) * ROWS].to_parquet(tmp / f"day{k}.parquet")
    unit = tmp / "unit.state"
    subprocess.run([sys.executable, "-m", "incipient", "monitor", "start", "--model", str(model_path), "--out",
                    str(unit)], check=True, capture_output=True)
    _run_child(["monitor", "update", unit, "--data", tmp / "day0.parquet"])  # first day: the estimator starts
    cli = [_run_child(["monitor", "update", unit, "--data", tmp / f"day{k}.parquet"])[0] for k in (1, 2, 3)]
    cli_s = float(np.median(cli))

    # --- a year in one process
    yunit = tmp / "year.state"
    subprocess.run([sys.executable, "-m", "incipient", "monitor", "start", "--model", str(model_path), "--out",
                    str(yunit)], check=True, capture_output=True)
    year_s, year_mb = _run_child(["monitor", "update", yunit, "--data", tmp / "year.parquet", "--out",
                                  tmp / "year_est.csv"])
    out = {"update_call_overhead_us": per_call_us, "monitor_update_call_us": monitor_call_us,
           "daily_update_ms": daily_ms, "daily_update_ms_online": daily_online_ms, "cli_update_s": cli_s,
           "year_update_s": year_s, "year_update_peak_mb": year_mb, "year_rows": len(df),
           "year_columns_in_file": len(df.columns), "cpu_count": os.cpu_count()}
    print(f"one sample per call: {per_call_us:.1f} us (estimator), {monitor_call_us:.1f} us (monitor)")
    print(f"one day in process: {daily_ms:.2f} ms FE, {daily_online_ms:.1f} ms with an MI stage")
    print(f"one day per CLI process: {cli_s:.2f} s; {len(df):,} rows in one process: {year_s:.1f} s, "
          f"peak {year_mb:.0f} MB")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
