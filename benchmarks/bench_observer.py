"""Throughput of the sliding-mode estimator loop (single-rate and multi-rate) against plain Python.

The plain-Python reference is the *same* algorithm: this script re-runs itself with NUMBA_DISABLE_JIT=1,
so the kernels execute in the interpreter.  The last stdout line is a JSON object with
samples_per_s_single_rate, samples_per_s_multi_rate, samples_per_s_python_reference (model samples / s).

    python benchmarks/bench_observer.py [--samples N]
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def _throughput(mode, n_model, repeats=3):
    from incipient import HammersteinModel, HammersteinPlant, SlidingModeFaultEstimator

    plant = HammersteinPlant()
    est = SlidingModeFaultEstimator(HammersteinModel.ideal(plant, 10.0), mode=mode)
    m = est.substeps
    rng = np.random.default_rng(1)
    y = plant.steady_output(0.3) + 1e-3 * rng.standard_normal(n_model * m)
    u = np.full((n_model, 1), 0.3)
    state = est.initial_state(y[0], u[0])
    est.update(y[: 10 * m], u[:10], state)  # compile / load from cache
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        est.update(y, u, state)
        best = min(best, time.perf_counter() - t0)
    return n_model / best


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=6_307_200, help="model samples (default: 2 years at 10 s)")
    parser.add_argument("--python-samples", type=int, default=20_000)
    parser.add_argument("--python-reference", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.python_reference:
        print(_throughput("single-rate", args.python_samples, repeats=1))
        return
    single = _throughput("single-rate", args.samples)
    multi = _throughput("multi-rate", args.samples // 10)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, __file__, "--python-reference", "--python-samples",
                          str(args.python_samples)], env=env, capture_output=True, text=True, check=True)
    python_ref = float(out.stdout.strip().splitlines()[-1])
    print(f"single-rate : {single:14,.0f} model samples/s ({args.samples:,} samples)")
    print(f"multi-rate  : {multi:14,.0f} model samples/s (10 fine steps each)")
    print(f"plain Python: {python_ref:14,.0f} model samples/s (NUMBA_DISABLE_JIT=1, single-rate)")
    print(f"speed-up single-rate / plain Python: {single / python_ref:,.0f}x")
    print(json.dumps({"samples_per_s_single_rate": single, "samples_per_s_multi_rate": multi,
                      "samples_per_s_python_reference": python_ref, "speedup": single / python_ref}))


if __name__ == "__main__":
    main()
