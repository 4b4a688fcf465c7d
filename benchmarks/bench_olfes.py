"""Time of the three-schedule two-year OLFES experiment (Table 5 schedules, Model A on D1, 24 % flow
reduction): simulation, off-line training and the three OLFES runs, the schedules in parallel on the
machine's cores.  The last stdout line is a JSON object with olfes_three_schedules_seconds.

    python benchmarks/bench_olfes.py
"""

import os

# one BLAS thread per worker process: the schedules already use both cores
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import copy  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

from incipient.learning import TABLE5_SCHEDULES, OnlineLearning  # noqa: E402
from incipient.paper import FIG15_DAYS, FOULING_REDUCTION_PER_YEAR  # noqa: E402
from incipient.presets import coil as C  # noqa: E402


def _run(args):
    name, model, y, exog, truth = args
    t0 = time.perf_counter()
    r = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), TABLE5_SCHEDULES[name]).run(y, exog, truth)
    return name, r.rmse(), time.perf_counter() - t0


def main():
    t0 = time.perf_counter()
    sub, rec = C.fouling_record("D1", FIG15_DAYS, FOULING_REDUCTION_PER_YEAR)
    y, exog, truth = C.model_inputs(rec, sub.design)
    t_sim = time.perf_counter() - t0
    model = C.train_coil_model()
    t_train = time.perf_counter() - t0 - t_sim
    workers = min(len(TABLE5_SCHEDULES), os.cpu_count() or 1)
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(_run, [(n, model, y, exog, truth) for n in TABLE5_SCHEDULES]))
    total = time.perf_counter() - t0
    for name, rmse, sec in results:
        print(f"{name:10s} RMSE {rmse:.4f}  ({sec:.1f} s)")
    print(f"simulation {t_sim:.1f} s, training {t_train:.1f} s, total {total:.1f} s on {workers} processes")
    print(json.dumps({"olfes_three_schedules_seconds": total, "simulation_seconds": t_sim, "workers": workers,
                      **{f"rmse_{n.replace('-', '_')}": r for n, r, _ in results}}))


if __name__ == "__main__":
    main()
