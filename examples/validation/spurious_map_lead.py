"""A lead measured on the validation plants, not built into the tool: is the spurious f̂ of a fault-free
record a function of the slow operating point, which a map fitted on fault-free data could take away?

For one plant of ``incipient validate`` (the same records: training 28 days seed 101, faulty and fault-free
twin 56 days seed 202; a second fault-free record of 56 days, seed 303, for one of the calibrations):

1. ``fit --tune`` on the training record, as the study does (the model written to the work directory);
2. ``estimate`` (FE) on every record;
3. features: each model input normalised to its declared range, low-passed with the FEF's time constant
   (from each record's start), and its square, and a constant; the output is left out (a sensor fault
   moves it, and the map would take the fault for model error);
4. least squares of f̂ on the features over the calibration record's valid samples from day 2 on, for
   three calibration records: the training record (``train``), its held-out last quarter alone
   (``quarter``), the second fault-free record (``second``);
5. the faulty run's FE RMSE (% of the final fault, valid samples from day 2) and the twin's 95 % quantile
   of |f̂|, before and after subtracting the map.

    python examples/validation/spurious_map_lead.py PLANT [WORK_DIR]

Prints one line per calibration.  VALIDATION.md ("A lead") has the table.
"""

import math
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from incipient.io.fit import fit_files, save_fit
from incipient.plants import validation as V
from incipient.studies.validation import _estimate, _write

DAY_S = 86_400.0
RECORDS = {"train": (28, 101, False), "second": (56, 303, False), "test": (56, 202, True), "twin": (56, 202, False)}


def _features(path, model, tau_s, dt):
    df = pd.read_parquet(path)
    a = math.exp(-dt / tau_s)
    cols = []
    for c in model.input_names:
        v = model.variables[c]
        x = (df[c].to_numpy() - v.lo) / (v.hi - v.lo)
        xf = lfilter([1 - a], [1, -a], x, zi=[a * x[0]])[0]
        cols += [xf, xf * xf]
    cols.append(np.ones(len(df)))
    return np.column_stack(cols)


def main(name, work):
    work = Path(work) / name
    work.mkdir(parents=True, exist_ok=True)
    paths = {}
    for label, (days, seed, fault) in RECORDS.items():
        paths[label] = work / f"{label}.parquet"
        if not paths[label].exists():
            _write(V.simulate(name, days, seed=seed, fault=fault), paths[label], fault)
    model_path = work / "model.npz"
    if not model_path.exists():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cfg, report = fit_files(V.example_config(name), [paths["train"]], options={"tune": True})
        save_fit(model_path, cfg, report)
    runs = {}
    for label in RECORDS:
        spec, runs[label], _ = _estimate(model_path, paths[label], None)
    model, dt = spec.model, spec.sample_time_s
    tau = sum(1.0 / abs(p.real) for p in np.roots(spec.estimator.fef.den))
    feats = {label: _features(paths[label], model, tau, dt) for label in RECORDS}
    skip = int(2 * DAY_S / dt)

    def scored(label):
        s = runs[label]["valid"].copy()
        s[:skip] = False
        return s

    test, twin = runs["test"], runs["twin"]
    final = float(test["fault"][np.flatnonzero(np.isfinite(test["fault"]) & (test["fault"] != 0))[-1]])
    m = scored("test") & np.isfinite(test["fault"])
    tw = scored("twin")

    def rmse_pct(f):
        return 100 * math.sqrt(np.mean((f[m] - test["fault"][m]) ** 2)) / abs(final)

    print(f"{name}: FE RMSE {rmse_pct(test['f_hat']):.1f} % of the final fault; twin 95 % of |f_hat| "
          f"{np.quantile(np.abs(twin['f_hat'][tw]), 0.95):.4g}")
    for cal, label in (("train", "train"), ("quarter", "train"), ("second", "second")):
        sel = scored(label)
        if cal == "quarter":
            sel[: int(0.75 * sel.size)] = False
        coef, *_ = np.linalg.lstsq(feats[label][sel], runs[label]["f_hat"][sel], rcond=None)
        fixed = test["f_hat"] - feats["test"] @ coef
        twin_fixed = twin["f_hat"] - feats["twin"] @ coef
        print(f"  map calibrated on {cal:8s}: FE RMSE {rmse_pct(fixed):.1f} %; twin 95 % of |f_hat| "
              f"{np.quantile(np.abs(twin_fixed[tw]), 0.95):.4g}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="spurious_map_"))
