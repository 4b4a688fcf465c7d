"""Throughput of the fuzzy relational model: batch identification, GRLS, compiled prediction.

Model: 4 antecedents x 5 sets (625 rules), 2 output sets, one year of 10 s samples (3.15 M).  The last
stdout line is a JSON object with batch_fit_seconds_one_year, grls_updates_per_s, predict_samples_per_s.
GRLS and prediction are timed ``--repeats`` times (default 3) and the median is reported: on a shared
machine a single run can be a third slower than the next.

    python benchmarks/bench_frm.py
"""

import argparse
import copy
import json
import statistics
import time

import numba
import numpy as np

from incipient import HammersteinPlant
from incipient.models import FuzzyRelationalModel, FuzzyVariable


def _median_seconds(run, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of GRLS and prediction (median)")
    args = parser.parse_args()
    n = 3_153_600
    rng = np.random.default_rng(0)
    plant = HammersteinPlant()
    levels = np.repeat(rng.uniform(0, 1, n // 30 + 1), 30)[:n]
    r = plant.simulate(n * 10.0, levels, dt_s=10.0)
    data = {"u": r.u, "m": rng.uniform(0, 1, n), "y": r.y}
    model = FuzzyRelationalModel(
        output="y", antecedents=(("u", 1), ("m", 1), ("y", 1), ("y", 2)),
        variables={"u": FuzzyVariable.uniform(0, 1, 5), "m": FuzzyVariable.uniform(0, 1, 5),
                   "y": FuzzyVariable.uniform(0, 1.05, 5)},
    )
    small = {k: v[:1000] for k, v in data.items()}
    model.fit(small)  # compile
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    t0 = time.perf_counter()
    model.fit(data)
    fit_1_s = time.perf_counter() - t0
    numba.set_num_threads(threads)
    t0 = time.perf_counter()
    model.fit(data)
    fit_s = time.perf_counter() - t0

    n_grls = 20_000
    grls = FuzzyRelationalModel(**{k: getattr(model, k) for k in ("output", "antecedents", "variables")},
                                forgetting=0.999)
    grls.partial_fit(small)
    chunk = {k: v[1000 : 1000 + n_grls] for k, v in data.items()}
    starts = iter([copy.deepcopy(grls) for _ in range(args.repeats)])  # each timed run from the same state
    grls_rate = (n_grls - grls.max_lag) / _median_seconds(lambda: next(starts).partial_fit(chunk), args.repeats)

    model.predict(small, "one-step")
    predict_rate = (n - model.max_lag) / _median_seconds(lambda: model.predict(data, "one-step"), args.repeats)
    print(f"batch fit, one year ({n:,} samples, {model.n_rules} rules): {fit_s:.2f} s on {threads} threads,"
          f" {fit_1_s:.2f} s on one")
    print(f"GRLS: {grls_rate:,.0f} updates/s ({model.n_rules} rules)")
    print(f"one-step prediction: {predict_rate:,.0f} samples/s")
    print(json.dumps({"batch_fit_seconds_one_year": fit_s, "batch_fit_seconds_one_year_one_thread": fit_1_s,
                      "threads": threads, "grls_updates_per_s": grls_rate,
                      "predict_samples_per_s": predict_rate}))


if __name__ == "__main__":
    main()
