"""Bad input through the command line, case by case: each gets one ``Error:`` line naming the file, key,
column or row (exit 1 for a file's contents, 2 for the command line) and leaves no output file, or gets
the documented handling (a ``WARNING:`` line; rows without a time column taken in file order).

Cases the library-level tests in test_cli.py already show through ``ModelConfig.from_dict`` are run here
as TOML files through ``incipient fit``; the output checks (``--out e.png``, ``e.parquet``, a missing
directory), the bad numbers of ``demo`` and ``simulate`` and the help texts are in test_cli.py."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from incipient.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CONFIG = (EXAMPLES / "hammerstein_model.toml").read_text()
ROWS = 300


def _fit(tmp, config_text, name):
    """Fit the Hammerstein example model on a short excitation record; returns (result, model path)."""
    from incipient import HammersteinPlant
    from incipient.experiments.identification import excitation_record

    train = tmp / "train.csv"
    if not train.exists():
        pd.DataFrame(excitation_record(HammersteinPlant(), 3_000, seed=1)).to_csv(train, index=False)
    (tmp / f"{name}.toml").write_text(config_text)
    res = CliRunner().invoke(main, ["fit", "--data", str(train), "--config", str(tmp / f"{name}.toml"),
                                    "--out", str(tmp / name), "--band-folds", "1"])  # the input is the point here
    return res, tmp / name


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A model written by `fit --out mymodel` (no suffix), one fitted with u's out_of_range = "error", and
    a short record to estimate on (t_s, u, y)."""
    tmp = tmp_path_factory.mktemp("bad_input")
    res, model = _fit(tmp, CONFIG, "mymodel")
    assert res.exit_code == 0, res.output
    strict = CONFIG.replace("[columns.u]\n", '[columns.u]\nout_of_range = "error"\n')
    res_strict, strict_model = _fit(tmp, strict, "strict.npz")
    assert res_strict.exit_code == 0, res_strict.output
    data = pd.read_csv(tmp / "train.csv").iloc[:ROWS].reset_index(drop=True)
    return {"dir": tmp, "model": model, "fit_output": res.output, "strict": strict_model, "data": data}


def _estimate(fitted, tmp_path, data, suffix=".csv", model=None, extra=()):
    path = tmp_path / f"d{suffix}"
    if suffix == ".parquet":  # a column with text in it is a column of strings in Parquet
        data.astype({c: str for c in data.columns if data[c].dtype == object}).to_parquet(path)
    else:
        data.to_csv(path, index=False)
    out = tmp_path / "e.csv"
    res = CliRunner().invoke(main, ["estimate", "--model", str(model or fitted["model"]), "--data", str(path),
                                    "--out", str(out), *extra])
    return res, out


def _one_error_line(res):
    lines = [line for line in res.output.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    return lines[0]


# ---------------------------------------------------------------------------------------- configuration


@pytest.mark.parametrize("old, new, message", [
    ("injection_gain = 0.1", "injection_gian = 0.1",
     "unknown key 'injection_gian' in [fault]; did you mean 'injection_gain'?"),
    ("relay = [", "c_1 = 2.0\nrelay = [", "unknown key 'c_1' in [estimator]; did you mean 'c1'?"),
    ("[estimator]", "[estimater]", "unknown key 'estimater' at the top level of the file; did you mean 'estimator'?"),
    ("[truth]", "[training]\nforgeting = 0.99\n\n[truth]",
     "unknown key 'forgeting' in [training]; did you mean 'forgetting'?"),
    ("gain = 1.0", "gain = true", "fault.gain: Input should be a valid number, got True"),
    ("lag = 1\n", "lag = 1.7\n", "antecedents.0.lag: Input should be a valid integer, got 1.7"),
    ("sets = 2", "sets = 4.5", "columns.y.sets: Input should be a valid integer, got 4.5"),
    ("relay = [0.0001, -0.0001, 0.5, -0.5]", "relay = 0.5", "estimator.relay: Input should be a valid list, got 0.5"),
    ("range = [0.0, 1.05]", 'range = "0-10"', "columns.y.range: Input should be a valid list, got '0-10'"),
    ("sample_time_s = 10.0", "sample_time_s = 0.0", "sample_time_s: Input should be greater than 0"),
    ("sample_time_s = 10.0", "sample_time_s = -10.0", "sample_time_s: Input should be greater than 0"),
])
def test_fit_names_the_config_mistake_and_writes_no_model(tmp_path, old, new, message):
    """Typos were ignored (defaults used), `gain = true` became +1, `lag = 1.7` became 1, `relay = 0.5`
    gave a traceback, `sample_time_s = -10` gave 'rows must be -10 s apart': each is now an error naming
    the file and the key."""
    changed = CONFIG.replace(old, new, 1)  # the first: `lag = 1` of u
    assert changed != CONFIG
    (tmp_path / "c.toml").write_text(changed)
    pd.DataFrame({"t_s": np.arange(50) * 10.0, "u": np.linspace(0, 1, 50), "y": np.linspace(0, 1, 50)}).to_csv(
        tmp_path / "d.csv", index=False)
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "d.csv"), "--config", str(tmp_path / "c.toml"),
                                    "--out", str(tmp_path / "m.npz")])
    line = _one_error_line(res)
    assert res.exit_code == 1 and f"{tmp_path / 'c.toml'}: " in line and message in line, res.output
    assert not (tmp_path / "m.npz").exists()
    res = CliRunner().invoke(main, ["config", str(tmp_path / "c.toml")])
    assert res.exit_code == 1 and message in res.output


# ------------------------------------------------------------------------------------------- model files


def test_fit_out_without_suffix_writes_exactly_that_name(fitted):
    """`fit --out mymodel` printed '-> mymodel' but wrote mymodel.npz."""
    model = fitted["model"]
    assert model.name == "mymodel" and model.is_file() and not model.with_name("mymodel.npz").exists()
    printed = fitted["fit_output"]
    assert re.search(rf"fitted \d+ rules on .* -> {re.escape(str(model))}\n", printed), printed


@pytest.mark.parametrize("kind", ["empty", "junk", "truncated", "foreign", "csv"])
def test_estimate_refuses_a_file_that_is_not_a_model(fitted, tmp_path, kind):
    """BadZipFile, 'Bad CRC-32', KeyError 'meta is not a file in the archive', or only 'Aborted!' for an
    empty file: now 'not an incipient model file', naming it, and no estimates written."""
    raw = fitted["model"].read_bytes()
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    content = {"empty": b"", "junk": b"PK\x03\x04 not a zip", "truncated": raw[: len(raw) // 2],
               "foreign": (tmp_path / "other.npz").read_bytes(), "csv": b"t_s,u,y\n0,0.5,20\n"}[kind]
    bad = tmp_path / f"{kind}.npz"
    bad.write_bytes(content)
    res, out = _estimate(fitted, tmp_path, fitted["data"], model=bad)
    line = _one_error_line(res)
    assert res.exit_code == 1 and "not an incipient model file" in line and f"{kind}.npz" in line, res.output
    assert "pickle" not in res.output  # numpy's advice to load a text file unsafely is not passed on
    assert not out.exists()


# ------------------------------------------------------------------------------------------ data to estimate


def _text_at(df, column, row, text):
    return df.astype({column: object}).assign(**{column: df[column].where(df.index != row, text)})


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("edit, message", [
    (lambda df: _text_at(df, "u", 7, "#VALUE!"), "column 'u' has a value that is not a number at row 7: '#VALUE!'"),
    (lambda df: _text_at(df, "y", 0, "--"), "column 'y' has a value that is not a number at row 0: '--'"),
    (lambda df: df.assign(t_s=df["t_s"].where(df.index != 4, np.nan)),
     "column 't_s' has a missing or non-finite time at row 4"),
    (lambda df: df.sample(frac=1.0, random_state=0).reset_index(drop=True), "column 't_s' must increase: row 1"),
    (lambda df: pd.concat([df.iloc[:5], df.iloc[3:]], ignore_index=True), "column 't_s' must increase: row 5"),
    (lambda df: df.iloc[:0], "has no rows to estimate"),
    (lambda df: df.drop(columns="u"), "lacks column(s) ['u']"),
])
def test_estimate_names_the_bad_column_and_row(fitted, tmp_path, edit, message, suffix):
    """Strings in a numeric column (no column or row named), NaN or shuffled times (accepted), a header
    only ('cannot reshape array of size 0'): each an error naming the column and row; no estimates file."""
    res, out = _estimate(fitted, tmp_path, edit(fitted["data"]), suffix)
    line = _one_error_line(res)
    assert res.exit_code == 1 and message in line, res.output
    assert not out.exists() and not list(tmp_path.glob(".e.csv.tmp-*"))


def test_estimate_refuses_a_data_file_of_another_kind(fitted, tmp_path):
    (tmp_path / "d.txt").write_text("t_s,u,y\n0,0.1,0.2\n")
    res = CliRunner().invoke(main, ["estimate", "--model", str(fitted["model"]), "--data", str(tmp_path / "d.txt"),
                                    "--out", str(tmp_path / "e.csv")])
    assert res.exit_code == 1 and "data file must end in .csv or .parquet, got 'd.txt'" in _one_error_line(res)


def test_values_outside_the_range_are_an_error_when_the_config_says_so(fitted, tmp_path):
    """`out_of_range = "error"` had no effect in `estimate`."""
    data = fitted["data"].copy()
    data.loc[12, "u"] = 1.02  # just outside [0, 1]: the clipping model would take it silently
    res, out = _estimate(fitted, tmp_path, data, model=fitted["strict"])
    line = _one_error_line(res)
    assert res.exit_code == 1 and re.search(r"column 'u' has 1.02 at row 12 \([\d.e+]+ s \(day [\d.]+\)\), outside its "
                                            r"range \[0, 1\]", line), res.output
    assert not out.exists()
    res, out = _estimate(fitted, tmp_path, data)
    assert res.exit_code == 0 and "outside its range" not in res.output and out.exists(), res.output


@pytest.mark.parametrize("column, convert", [("y", lambda v: v + 273.15), ("u", lambda v: 100.0 * v)])
def test_estimate_warns_about_data_in_other_units(fitted, tmp_path, column, convert):
    """Data in Kelvin, or a valve in percent, gave f_hat = -0.9999 with no warning: now a WARNING line
    naming the column (docs/trend-logs.md, "A units check"); `fit` refuses such data (test_cli.py)."""
    data = fitted["data"].assign(**{column: convert(fitted["data"][column])})
    res, out = _estimate(fitted, tmp_path, data)
    assert res.exit_code == 0, res.output
    assert re.search(rf"WARNING: column '{column}': \d+ value\(s\) far outside its range .* wrong units\?",
                     res.output), res.output
    assert np.isfinite(pd.read_csv(out)["f_hat"]).all()


def test_rows_without_a_time_column_are_taken_in_file_order(fitted, tmp_path):
    """Shuffled rows without t_s cannot be detected; the documented handling (docs/trend-logs.md): rows in
    file order, sample_time_s apart from 0 s, the same numbers as with a time column on that grid."""
    assert "Without a time column, rows are taken in file order" in (
        Path(__file__).resolve().parents[1] / "docs" / "trend-logs.md").read_text()
    data = fitted["data"].assign(t_s=np.arange(ROWS) * 10.0)
    res, out = _estimate(fitted, tmp_path, data)
    assert res.exit_code == 0, res.output
    with_time = pd.read_csv(out)
    res, out = _estimate(fitted, tmp_path, data.drop(columns="t_s"))
    assert res.exit_code == 0, res.output
    without = pd.read_csv(out)
    assert np.array_equal(without["t_s"], np.arange(ROWS) * 10.0)
    assert np.array_equal(without["f_hat"], with_time["f_hat"]) and np.ptp(without["f_hat"]) > 0


# -------------------------------------------------------------------------------------------- outputs


def test_monitor_outputs_are_checked_before_any_work(fitted, tmp_path):
    """An --out directory that does not exist, or a suffix that is not a table, is a usage error before the
    update runs (it once failed only after the first batch was estimated) and the unit is unchanged."""
    state = tmp_path / "u.state"
    res = CliRunner().invoke(main, ["monitor", "start", "--model", str(fitted["model"]), "--out", str(state)])
    assert res.exit_code == 0, res.output
    fitted["data"].to_csv(tmp_path / "d.csv", index=False)
    before = state.read_bytes()
    for out, message in ((tmp_path / "no" / "e.csv", "does not exist"), (tmp_path / "e.png", "must end in .csv")):
        res = CliRunner().invoke(main, ["monitor", "update", str(state), "--data", str(tmp_path / "d.csv"),
                                        "--out", str(out)])
        assert res.exit_code == 2 and message in res.output and "--out" in res.output, res.output
        assert state.read_bytes() == before
    res = CliRunner().invoke(main, ["monitor", "plot", str(state), "--out", str(tmp_path / "no" / "u.png")])
    assert res.exit_code == 2 and "does not exist" in res.output, res.output


def test_text_in_a_numeric_column_names_its_row_across_batches(tmp_path):
    """A long file is read in blocks: the row named is the row of the file, not of the block."""
    from incipient.io.tables import read_columns

    df = pd.DataFrame({"t_s": np.arange(1_000) * 10.0, "u": np.linspace(0, 1, 1_000)})
    _text_at(df, "u", 777, "{stale}").to_csv(tmp_path / "d.csv", index=False)
    with pytest.raises(ValueError, match=re.escape("column 'u' has a value that is not a number at row 777: "
                                                   "'{stale}'")):
        list(read_columns(tmp_path / "d.csv", ["u"], ["t_s"], batch_rows=100))
    # a column with no number at all is left to the caller (text timestamps get their own message)
    pd.DataFrame({"t_s": ["2026-07-01 00:00"] * 3, "u": [0.1] * 3}).to_csv(tmp_path / "t.csv", index=False)
    (block,) = read_columns(tmp_path / "t.csv", ["t_s", "u"])
    assert block["t_s"].dtype == object and block["u"].dtype == float


# ------------------------------------------------------------------------------------------- progress


def test_estimate_shows_progress_on_a_terminal_only(fitted, tmp_path):
    """FE-only `estimate` showed no progress: a bar with the file's row count goes to stderr when it is a
    terminal, and nothing when it is not (a log, a pipe)."""
    import fcntl
    import pty
    import struct
    import termios

    fitted["data"].to_csv(tmp_path / "d.csv", index=False)
    args = ["estimate", "--model", str(fitted["model"]), "--data", str(tmp_path / "d.csv"),
            "--out", str(tmp_path / "e.csv")]
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 columns wide
    proc = subprocess.Popen([sys.executable, "-m", "incipient", *args], stdout=subprocess.DEVNULL, stderr=slave,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert proc.wait() == 0
    terminal = b"".join(chunks).decode(errors="replace")
    assert re.search(r"estimate:\s+\d+%\|", terminal) and f"/{ROWS} " in terminal, terminal
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0 and "estimate:" not in res.output and "%|" not in res.output, res.output


# -------------------------------------------------------------------------------------------- signals


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_estimate_leaves_no_estimates_file(fitted, tmp_path, sig):
    """SIGINT or SIGTERM during a write left a readable but truncated CSV (16k of 518k rows): now the file
    is absent (the signal came while it was being written) or whole (the run finished first)."""
    import time

    big = fitted["dir"] / "big.parquet"
    if not big.exists():
        from incipient import HammersteinPlant

        r = HammersteinPlant().simulate(3_000_000.0, 0.3, dt_s=10.0)
        pd.DataFrame({"t_s": r.t_s, "u": r.u, "y": r.y}).to_parquet(big)
    rows = pd.read_parquet(big, columns=["t_s"]).shape[0]
    out = tmp_path / "e.csv"

    def default_sigint():  # a child of a shell without job control would otherwise ignore SIGINT
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen([sys.executable, "-m", "incipient", "estimate", "--model", str(fitted["model"]),
                             "--data", str(big), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=default_sigint,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    deadline = time.monotonic() + 120
    while proc.poll() is None and not list(tmp_path.glob(".e.csv.tmp-*")) and time.monotonic() < deadline:
        time.sleep(0.002)
    writing = bool(list(tmp_path.glob(".e.csv.tmp-*")))
    proc.send_signal(sig)
    _, err = proc.communicate()
    code = proc.returncode
    interrupted = code == -signal.SIGTERM if sig == signal.SIGTERM else code == 1 and b"Aborted!" in err
    assert code == 0 or interrupted, f"estimate failed on its own ({code}): {err.decode()[-500:]}"
    if code == 0:
        assert len(pd.read_csv(out)) == rows
    else:
        assert writing, "the signal came before the estimates were being written"
        assert not out.exists()
    if sig == signal.SIGINT and code != 0:
        assert not list(tmp_path.glob(".e.csv.tmp-*")), "an interrupted write cleans up its temporary file"
