"""Fuzzing the command line over configurations and data files: whatever the input, `fit` and `estimate`
end with exit code 0 (and finite estimates in a complete file) or with a one-line error (exit 1 or 2) and no
output file — never a traceback, never a half-written file."""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from incipient.cli import main

BASE = {
    "sample_time_s": 10.0, "output": "y",
    "antecedents": [{"column": "u", "lag": 1}, {"column": "y", "lag": 1}],
    "columns": {"u": {"range": [0.0, 1.0], "sets": 3}, "y": {"range": [0.0, 1.0], "sets": 3}},
    "fault": {"column": "u", "gain": 1.0, "injection_gain": 0.1},
    "estimator": {"relay": [0.0001, -0.0001, 0.5, -0.5]},
}
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=4), st.lists(st.floats(-2, 2), max_size=5))
PATHS = [("sample_time_s",), ("output",), ("antecedents", 0, "lag"), ("antecedents", 1, "column"),
         ("columns", "u", "range"), ("columns", "u", "sets"), ("columns", "y", "breakpoints"),
         ("fault", "column"), ("fault", "gain"), ("fault", "injection_gain"), ("estimator", "c1"),
         ("estimator", "relay"), ("estimator", "fef_tau_s"), ("estimator", "switching"), ("training", "forgetting"),
         ("estimater",), ("fault", "injection_gian")]


def _toml(d, prefix=""):
    """A small TOML writer for the generated configurations (values as TOML literals)."""
    def lit(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
        if isinstance(v, (int,)):
            return str(v)
        if isinstance(v, str):
            return '"' + v.replace("\\\\", "\\\\\\\\").replace('"', '\\\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(lit(x) for x in v) + "]"
        return None

    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.append((k, v))
        elif v is not None:
            lines.append(f"{k} = {lit(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, list):
            for item in v:
                lines.append(f"[[{name}]]")
                lines += [f"{ik} = {lit(iv)}" for ik, iv in item.items() if iv is not None]
        else:
            simple = {ik: iv for ik, iv in v.items() if not isinstance(iv, dict)}
            lines.append(f"[{name}]")
            lines += [f"{ik} = {lit(iv)}" for ik, iv in simple.items() if iv is not None]
            for ik, iv in v.items():
                if isinstance(iv, dict):
                    lines.append(f"[{name}.{ik}]")
                    lines += [f"{jk} = {lit(jv)}" for jk, jv in iv.items() if jv is not None]
    return "\n".join(lines) + "\n"


def _mutate(cfg, path, value):
    d = cfg
    for p in path[:-1]:
        if isinstance(d, list):
            d = d[p]
        else:
            d = d.setdefault(p, {})
            if not isinstance(d, (dict, list)):
                return cfg
    if isinstance(d, dict):
        d[path[-1]] = value
    return cfg


@st.composite
def cases(draw):
    cfg = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(0, 2))):
        cfg = _mutate(cfg, draw(st.sampled_from(PATHS)), draw(JUNK))
    n = draw(st.sampled_from([0, 1, 5, 60, 400]))
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    u = rng.uniform(0, 1, n)
    y = np.convolve(u, [0.3, 0.3, 0.4])[:n] if n else u
    df = pd.DataFrame({"t_s": np.arange(n) * 10.0, "u": u, "y": y})
    kind = draw(st.sampled_from(["clean", "nan", "string", "gap", "drop", "constant", "shuffle", "scale"]))
    if n and kind == "nan":
        df.loc[draw(st.integers(0, n - 1)), draw(st.sampled_from(["u", "y", "t_s"]))] = np.nan
    elif n and kind == "string":
        df = df.astype(object)
        df.loc[draw(st.integers(0, n - 1)), draw(st.sampled_from(["u", "y"]))] = "#VALUE!"
    elif n > 3 and kind == "gap":
        df = df.drop(index=[1, 2])
    elif kind == "drop":
        df = df.drop(columns=[draw(st.sampled_from(["u", "y", "t_s"]))])
    elif kind == "constant":
        df["u"] = 0.5
    elif kind == "shuffle":
        df = df.sample(frac=1.0, random_state=1)
    elif kind == "scale":
        df["y"] = df["y"] * 100.0
    return cfg, df, draw(st.sampled_from([".csv", ".parquet"])), draw(st.sampled_from([None, "1,1"]))


def _check(tmp: Path, cfg, df, suffix, online):
    for p in tmp.iterdir():
        p.unlink()
    (tmp / "c.toml").write_text(_toml(cfg))
    data = tmp / f"d{suffix}"
    if suffix == ".parquet":  # Parquet columns have one type: a column with an error cell is text throughout
        df = df.apply(lambda c: c.astype(str) if c.dtype == object else c)
        df.to_parquet(data)
    else:
        df.to_csv(data, index=False)
    runner = CliRunner()
    res = runner.invoke(main, ["fit", "--data", str(data), "--config", str(tmp / "c.toml"), "--out", str(tmp / "m.npz")])
    _no_traceback(res)
    if res.exit_code != 0:
        assert not (tmp / "m.npz").exists()
        return
    args = ["estimate", "--model", str(tmp / "m.npz"), "--data", str(data), "--out", str(tmp / "e.csv")]
    res = runner.invoke(main, args + (["--online", online] if online else []))
    _no_traceback(res)
    if res.exit_code == 0:
        est = pd.read_csv(tmp / "e.csv")
        assert len(est) and np.isfinite(est["f_hat"]).all()
    else:
        assert not (tmp / "e.csv").exists()


def _no_traceback(res):
    assert res.exit_code in (0, 1, 2), res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert "Traceback" not in res.output
    if res.exit_code:
        assert "Error:" in res.output, res.output


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(case=cases())
def test_cli_fuzz_small(tmp_path, case):
    _check(tmp_path, *case)


@pytest.mark.slow
@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(case=cases())
def test_cli_fuzz_many(tmp_path, case):
    _check(tmp_path, *case)


def test_toml_writer_round_trips_the_base_config():
    assert tomllib.loads(_toml(BASE)) == BASE
