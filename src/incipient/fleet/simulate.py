"""A simulated fleet to test on: N cooling-coil units of designs D1-D9 with random faults, their data files
(the measured columns the model uses and ``t_s``, nothing else), the truth kept apart, a manifest and the
model(s).

Layout of ``OUT``::

    OUT/fleet.toml                the manifest
    OUT/models/D1.npz ...         models="per-design" (the default): one model per design in the fleet, each
                                  fitted on 28 fault-free days of its design with the fan's air flow moving
                                  (AirFlowSchedule(0.6, 1.05), seed 11), examples/coil_model.toml's FRM with
                                  the air-flow range and injection gain scaled to the design's air flow
    OUT/models/coil.npz           models="shared": the README's model (D1) for every unit, in [defaults]
    OUT/data/<id>.parquet         t_s, t_ao_degc, u_v, m_air_desired_kg_s (daily=True: OUT/data/<id>/day-NNNN.parquet)
    OUT/truth.parquet             one row per unit: design, fault, onset, rate, final size, seed
    OUT/truth/<id>.parquet        t_s and the true fault per sample (fault_air_flow_reduction_kg_s, ...)
    OUT/simulation.json           the fleet seed and the settings

The data are sampled every ``sample_time_s`` (default 10 s, the paper's FRM sample time; 60 s is a
building trend log's minute): the plant is simulated at 10 s and every k-th row is kept, an instantaneous
sample as a trend log records it, and the models are fitted on data sampled the same way.

Scenarios (drawn from the fleet seed, each unit's simulator seed recorded): designs in a shuffled cycle over
D1-D9 (every design appears once there are nine units); a unit is healthy with probability
``healthy_fraction``, otherwise it gets air-side fouling (an air-flow reduction growing at 5-30 % of design
flow per year) or an actuator drift (an offset growing at 0.05-0.3 of travel per year), with equal
probability, from an onset uniform over the first half of the record.  The air flow of every unit is held at
its design value (the model was trained on a moving one).

Why per-design models by default: the shared D1 model estimates a design-mismatch "fault" on the other
designs (healthy units after 3 days: D5 0.83 kg/s, D8 0.32, D2 0.25, D3 0.17, D6 at the relay's limit,
-1.0), which would swamp the ranking; a model per design estimates a healthy unit at 0.001-0.015 kg/s and
a 20 %-per-year fouling at 20 days within 0.008 kg/s of the truth (D1, D2, D3, D5, D6, D8, D9 measured).
"""

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["simulate_fleet", "SimulatedFleet", "coil_model_config", "fit_coil_model", "FAULT_KINDS",
           "RATE_PER_YEAR", "TRAIN_DAYS", "TRAIN_SEED", "TRAIN_AIR_FLOW", "MODEL_CHOICES", "SIM_STEP_S"]

FAULT_KINDS = ("none", "fouling", "actuator-drift")
#: range of the random fault rates, per year (fouling: fraction of design air flow; actuator: of travel)
RATE_PER_YEAR = {"fouling": (0.05, 0.30), "actuator-drift": (0.05, 0.30)}
#: the training record of the model (the README's worked example)
TRAIN_DAYS = 28
TRAIN_SEED = 11
TRAIN_AIR_FLOW = (0.6, 1.05)
MODEL_CHOICES = ("shared", "per-design")
#: the simulator's recorded step, s: a fleet's sample time is a whole multiple of it
SIM_STEP_S = 10.0
#: D1's nominal air flow, kg/s: the shared model's air-flow range and injection gain are for it
_D1_AIR_KG_S = 4.0


def coil_model_config(m_air_nom_kg_s=_D1_AIR_KG_S, sample_time_s=SIM_STEP_S):
    """The coil FRM's configuration (``examples/coil_model.toml`` without its ``[truth]`` table: the data of a
    fleet carry no truth), with the air-flow range (0.55-1.05 of nominal) and the injection gain (half the
    nominal flow per unit) for a coil of ``m_air_nom_kg_s``, sampled every ``sample_time_s``."""
    scale = float(m_air_nom_kg_s) / _D1_AIR_KG_S
    return {
        "sample_time_s": float(sample_time_s),
        "output": "t_ao_degc",
        "antecedents": [{"column": "u_v", "lag": 1}, {"column": "m_air_desired_kg_s", "lag": 1},
                        {"column": "t_ao_degc", "lag": 1}, {"column": "t_ao_degc", "lag": 2}],
        "columns": {"u_v": {"range": [0.0, 10.0], "breakpoints": [0.0, 0.05, 0.12, 0.25, 0.45, 0.7, 1.0]},
                    "m_air_desired_kg_s": {"range": [2.2 * scale, 4.2 * scale], "sets": 3},
                    "t_ao_degc": {"range": [12.0, 30.0], "sets": 5}},
        "fault": {"column": "m_air_desired_kg_s", "gain": -1.0, "injection_gain": 2.0 * scale},
        "estimator": {"c1": 5.0, "c2": 1.0, "switching": "relay", "relay": [0.001, -0.001, 0.5, -0.5],
                      "aaf_tau_s": 1800.0, "fef_tau_s": 14400.0},
    }


def _decimation(sample_time_s):
    """Rows of the 10-s simulation per sample (``sample_time_s`` a whole multiple of :data:`SIM_STEP_S`)."""
    k = float(sample_time_s) / SIM_STEP_S
    if not (np.isfinite(k) and k >= 1.0 and abs(k - round(k)) < 1e-9):
        raise ValueError(f"sample_time_s must be a whole multiple of the simulator's {SIM_STEP_S:g} s step, "
                         f"got {sample_time_s!r}")
    return int(round(k))


def _sampled(rec, columns, sample_time_s):
    """The columns of a 10-s simulation record kept every ``sample_time_s`` (the rows at t = T, 2T, ...)."""
    k = _decimation(sample_time_s)
    return {c: np.asarray(rec[c])[k - 1::k] for c in columns}


def fit_coil_model(path, design="D1", days=TRAIN_DAYS, seed=TRAIN_SEED, per_design=False, sample_time_s=SIM_STEP_S):
    """Fit the coil FRM on ``days`` of fault-free data of ``design`` with the air flow moving (sampled every
    ``sample_time_s``) and write it to
    ``path`` as ``incipient fit`` does without ``--tune``: the last quarter of the record held out, the fit
    refined for free run (:func:`~incipient.trust.fitting.fit_for_estimation`), the fault channel checked
    and the band calibrated on the held-out fault-free days, with the configured estimator settings; the
    model keeps its configuration and that trust record, so a unit started from it has a validity rule, a
    band and the default alarm rule.  Unlike ``incipient fit`` the band comes from the held-out quarter
    alone (``band_folds=1``): a test fleet's models need a band, not the three more fits per design that
    pooling every quarter costs."""
    import pandas as pd

    from ..io.config import ModelConfig, check_training_data
    from ..plants.coil import AirFlowSchedule, CoolingCoilSubsystem
    from ..trust.fitting import FitOptions, fit_for_estimation
    from ..units import DAY_S

    sub = CoolingCoilSubsystem(design)
    cfg = ModelConfig.from_dict(coil_model_config(sub.design.coil.m_air_nom_kg_s if per_design else _D1_AIR_KG_S,
                                                  sample_time_s))
    duration = round(days * DAY_S / sample_time_s) * sample_time_s
    rec = sub.simulate(duration, air_flow=AirFlowSchedule(*TRAIN_AIR_FLOW), seed=seed)
    model = cfg.model()
    table = pd.DataFrame(_sampled(rec, ("t_s", model.output, *model.input_names), sample_time_s))
    segments = cfg.segments(table, model)
    check_training_data(cfg, model, {c: np.concatenate([s[c] for s in segments]) for c in segments[0]})
    v = cfg.validity  # the options `incipient fit` takes from the configuration (io.fit.fit_files)
    options = FitOptions(min_coverage=v["min_coverage"], weak_fraction=v["weak_fraction"], integrating=v["integrating"],
                         settle_start_multiple=v["settle_start_multiple"],
                         settle_restart_multiple=v["settle_restart_multiple"], conditions=cfg.validity_conditions(),
                         band_folds=1)
    report = fit_for_estimation(model, segments, cfg.estimator, None, options)
    return report.model.save(path, extra={"config": cfg.raw, "trust": report.trust_dict()})


@dataclass(frozen=True)
class SimulatedFleet:
    """What :func:`simulate_fleet` wrote: paths, and the scenario of every unit (the truth table's rows)."""

    out_dir: Path
    manifest: Path
    models: dict
    truth: Path
    units: list = field(default_factory=list)
    seconds: float = 0.0

    def truth_table(self):
        import pandas as pd

        return pd.read_parquet(self.truth)


def _scenarios(n_units, duration_s, seed, healthy_fraction, designs):
    from ..units import YEAR_S

    rng = np.random.default_rng(seed)
    order = list(rng.permutation(designs))
    out = []
    width = max(4, len(str(n_units)))
    for i in range(n_units):
        healthy = rng.random() < healthy_fraction
        kind = "none" if healthy else FAULT_KINDS[1 + int(rng.integers(2))]
        onset = float(np.round(rng.uniform(0.0, 0.5 * duration_s) / 10.0) * 10.0)
        lo, hi = RATE_PER_YEAR.get(kind, (0.0, 0.0))
        rate = float(rng.uniform(lo, hi)) if kind != "none" else 0.0
        out.append({"unit": f"ahu-{i + 1:0{width}d}", "design": str(order[i % len(order)]), "fault": kind,
                    "onset_s": onset if kind != "none" else None, "rate_per_year": rate,
                    "rate_per_s": rate / YEAR_S, "seed": int(rng.integers(0, 2**31 - 1))})
    return out


def _faults(sc):
    from ..faults import Ramp
    from ..plants.coil import ActuatorFault, CoilFaults, FoulingFault

    if sc["fault"] == "fouling":
        return CoilFaults(fouling=FoulingFault(Ramp(sc["rate_per_s"], sc["onset_s"])))
    if sc["fault"] == "actuator-drift":
        return CoilFaults(actuator=ActuatorFault(offset=Ramp(sc["rate_per_s"], sc["onset_s"])))
    return CoilFaults()


#: the truth columns kept apart from the data
TRUTH_COLUMNS = ("fault_air_flow_reduction_kg_s", "fault_air_flow_reduction", "fault_actuator_offset")


def _write_parquet(columns, path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io.tables import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(columns), tmp)
    return path


def _simulate_unit(sc, duration_s, data_columns, out_dir, daily, sample_time_s):
    """Simulate one unit, write its data (and daily pieces) and its truth; return the scenario with the
    final fault sizes."""
    from ..plants.coil import CoolingCoilSubsystem
    from ..units import DAY_S

    sub = CoolingCoilSubsystem(sc["design"])
    rec = sub.simulate(duration_s, faults=_faults(sc), seed=sc["seed"])
    cols = _sampled(rec, ("t_s", *data_columns), sample_time_s)
    uid = sc["unit"]
    if daily:
        day = np.ceil(cols["t_s"] / DAY_S - 1e-9).astype(int)
        for d in np.unique(day):
            k = day == d
            _write_parquet({c: v[k] for c, v in cols.items()}, out_dir / "data" / uid / f"day-{int(d):04d}.parquet")
    else:
        _write_parquet(cols, out_dir / "data" / f"{uid}.parquet")
    truth = {"t_s": cols["t_s"], **_sampled(rec, TRUTH_COLUMNS, sample_time_s)}
    _write_parquet(truth, out_dir / "truth" / f"{uid}.parquet")
    return {**sc, "m_air_nom_kg_s": sub.design.coil.m_air_nom_kg_s, "days": duration_s / DAY_S,
            "final_air_flow_reduction": float(truth["fault_air_flow_reduction"][-1]),
            "final_air_flow_reduction_kg_s": float(truth["fault_air_flow_reduction_kg_s"][-1]),
            "final_actuator_offset": float(truth["fault_actuator_offset"][-1])}


def simulate_fleet(out_dir, n_units, days, seed=0, daily=False, models="per-design", healthy_fraction=0.3,
                   designs=None, progress=None, fitting=None, train_days=TRAIN_DAYS, sample_time_s=SIM_STEP_S):
    """Simulate a fleet of ``n_units`` coil units for ``days`` each and write it to ``out_dir`` (module
    docstring), its models fitted on ``train_days`` of fault-free data (default :data:`TRAIN_DAYS`; the fit,
    about a minute at 28 days, takes time in proportion), the data and the models sampled every
    ``sample_time_s`` (default 10 s; a whole multiple of it).  ``fitting(design)`` is called as each model's fit
    starts (``"shared"`` for the shared model), ``progress(n)`` after each unit.  Returns a
    :class:`SimulatedFleet`."""
    from ..plants.coil import DESIGNS
    from ..units import DAY_S
    from .manifest import FleetManifest, UnitEntry

    t0 = time.perf_counter()
    if int(n_units) != n_units or n_units < 1:
        raise ValueError(f"units must be a whole number >= 1, got {n_units!r}")
    if not days > 0:
        raise ValueError(f"days must be positive, got {days!r}")
    if models not in MODEL_CHOICES:
        raise ValueError(f"models must be one of {MODEL_CHOICES}, got {models!r}")
    if not train_days >= 2:
        raise ValueError(f"train_days must be at least 2 (a quarter of them is held out), got {train_days!r}")
    if not 0.0 <= healthy_fraction <= 1.0:
        raise ValueError(f"healthy_fraction must be in [0, 1], got {healthy_fraction!r}")
    _decimation(sample_time_s)
    duration = round(days * DAY_S / sample_time_s) * sample_time_s
    if duration < sample_time_s:
        raise ValueError(f"days={days!r} is shorter than one sample ({sample_time_s:g} s)")
    designs = list(designs or DESIGNS)
    unknown = [d for d in designs if d not in DESIGNS]
    if unknown:
        raise ValueError(f"unknown design(s) {unknown}; known: {list(DESIGNS)}")
    out_dir = Path(out_dir)
    if (out_dir / "fleet.toml").exists():
        raise FileExistsError(f"{out_dir} already holds a fleet (fleet.toml): choose another directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    scenarios = _scenarios(int(n_units), duration, seed, healthy_fraction, designs)

    model_paths = {}
    (out_dir / "models").mkdir(exist_ok=True)
    fitting = fitting or (lambda design: None)
    if models == "shared":
        fitting("shared")
        model_paths["shared"] = fit_coil_model(out_dir / "models" / "coil.npz", days=train_days,
                                               sample_time_s=sample_time_s)
    else:
        for d in sorted({sc["design"] for sc in scenarios}):
            fitting(d)
            model_paths[d] = fit_coil_model(out_dir / "models" / f"{d}.npz", design=d, per_design=True,
                                            days=train_days, sample_time_s=sample_time_s)
    config = coil_model_config()
    data_columns = list(dict.fromkeys([config["output"], *(a["column"] for a in config["antecedents"])]))
    rows = []
    for sc in scenarios:
        rows.append(_simulate_unit(sc, duration, data_columns, out_dir, daily, sample_time_s))
        if progress is not None:
            progress(1)
    import pandas as pd

    truth_path = out_dir / "truth.parquet"
    _write_parquet({c: pd.Series([r[c] for r in rows]).to_numpy() for c in rows[0]}, truth_path)
    entries = []
    for sc in rows:
        data = (out_dir / "data" / sc["unit"] / "day-*.parquet") if daily else (out_dir / "data" / f"{sc['unit']}.parquet")
        model = model_paths["shared"] if models == "shared" else model_paths[sc["design"]]
        entries.append(UnitEntry(sc["unit"], (str(data.resolve()),), str(Path(model).resolve())))
    manifest = FleetManifest(tuple(entries), str(out_dir / "fleet.toml"))
    info = {"seed": seed, "units": int(n_units), "days": duration / DAY_S, "sample_time_s": float(sample_time_s),
            "daily": bool(daily), "models": models,
            "healthy_fraction": healthy_fraction, "designs": designs,
            "train": {"design": "D1" if models == "shared" else "each", "days": float(train_days), "seed": TRAIN_SEED,
                      "air_flow": list(TRAIN_AIR_FLOW)},
            "data_columns": ["t_s", *data_columns], "truth_columns": list(TRUTH_COLUMNS)}
    from ..io.tables import atomic_path

    with atomic_path(out_dir / "simulation.json") as tmp:
        tmp.write_text(json.dumps(info, indent=2))
    manifest.to_toml(out_dir / "fleet.toml")  # last: a fleet directory with fleet.toml is complete
    return SimulatedFleet(out_dir, out_dir / "fleet.toml", {k: Path(v) for k, v in model_paths.items()}, truth_path,
                          rows, time.perf_counter() - t0)
