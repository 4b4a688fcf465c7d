"""The coil's building-automation scenario written as a vendor's trend-log export (CSV).

What :func:`write_trend_log` makes of a record of :func:`~.building.simulate_coil_building`, as a
building-automation system would export it:

- a ``Timestamp`` column of local wall-clock times without a zone (``7/3/2017 13:05``), in
  ``time_zone``; a record that spans the autumn daylight-saving change shows the repeated hour twice, in
  the order it was lived; one that spans the spring change skips an hour of clock time (no sample is
  lost);
- vendor-style point names, some with a trailing blank (``AHU-1:SA-T ``);
- temperatures in degF rounded to 0.1, the valve and damper commands and humidity in percent rounded to
  0.1, the commanded air flow in cfm rounded to 1 (from kg/s at ``density_kg_m3``), the fan status as
  ``On``/``Off`` logged on change of value only (an empty cell between changes);
- a few ``#VALUE!`` cells in the supply-air temperature and the valve command, and whole rows missing
  where the logger was down (``gaps``).

The conversions here are written out by hand (not through the reader's pint conversions), so that reading
the file back checks them independently.
"""

import numpy as np

__all__ = ["write_trend_log", "simulate_trend_log", "TREND_LOG_POINTS", "DEFAULT_GAPS", "CFM_M3_S"]

#: one cubic foot per minute in m3/s (0.3048**3 / 60)
CFM_M3_S = 0.3048**3 / 60.0
#: the export's point name per record column (vendor style; several end in a blank, as exports often do)
TREND_LOG_POINTS = {"t_ao_degc": "AHU-1:SA-T ", "t_aod_degc": "AHU-1:SA-T-SP", "u_v": "AHU-1:CLG-VLV ",
                    "m_air_desired_kg_s": "AHU-1:SA-FLOW", "fan_on": "AHU-1:SF-S ", "t_ai_degc": "AHU-1:MA-T",
                    "rh_ai_pct": "AHU-1:MA-RH", "t_oa_degc": "AHU-1:OA-T ", "t_cws_degc": "AHU-1:CHWS-T",
                    "oa_fraction": "AHU-1:OAD"}
#: the logger's outages: (where, as a fraction of the record; how long, s)
DEFAULT_GAPS = ((0.3, 600.0), (0.55, 7200.0), (0.8, 120.0))


def _degf(t_degc):
    return np.round(np.asarray(t_degc) * 1.8 + 32.0, 1)


def write_trend_log(record, path, start="2017-07-03 00:00", time_zone="America/New_York", gaps=DEFAULT_GAPS,
                    n_error_cells=4, density_kg_m3=1.2, seed=0):
    """Write ``record`` (a :class:`~incipient.plants.validation.PlantRecord` of the coil in building
    operation: ``t_s`` from the start, s) as a vendor-style trend-log CSV at ``path``.

    ``start``: the local wall-clock time of ``t_s = 0`` in ``time_zone`` (IANA); ``gaps``: rows left out,
    (fraction of the record, seconds) each; ``n_error_cells``: ``#VALUE!`` cells in the supply-air
    temperature and in the valve command each, at rows drawn with ``seed``.  Returns a dict with the
    path, the rows written and the times (s, as in the record) of the rows left out."""
    import pandas as pd

    df = record.to_dataframe() if hasattr(record, "to_dataframe") else pd.DataFrame(record)
    t = df["t_s"].to_numpy(dtype=float)
    rng = np.random.default_rng(seed)
    keep = np.ones(len(t), dtype=bool)
    span = t[-1] - t[0]
    for where, seconds in gaps:
        a = t[0] + where * span
        keep &= ~((t >= a) & (t < a + seconds))
    origin = pd.Timestamp(start).tz_localize(time_zone)
    local = (origin.tz_convert("UTC") + pd.to_timedelta(t, unit="s")).tz_convert(time_zone)
    stamps = [f"{d.month}/{d.day}/{d.year} {d.hour}:{d.minute:02d}" for d in local]
    fan = np.where(df["fan_on"].to_numpy() > 0.5, "On", "Off")
    changed = np.r_[True, fan[1:] != fan[:-1]]
    cols = {
        "Timestamp": stamps,
        TREND_LOG_POINTS["t_ao_degc"]: [f"{v:.1f}" for v in _degf(df["t_ao_degc"])],
        TREND_LOG_POINTS["t_aod_degc"]: [f"{v:.1f}" for v in _degf(df["t_aod_degc"])],
        TREND_LOG_POINTS["u_v"]: [f"{v:.1f}" for v in np.round(10.0 * df["u_v"].to_numpy(), 1)],
        TREND_LOG_POINTS["m_air_desired_kg_s"]: [f"{v:.0f}" for v in
                                                 np.round(df["m_air_desired_kg_s"].to_numpy() / density_kg_m3
                                                          / CFM_M3_S)],
        TREND_LOG_POINTS["fan_on"]: np.where(changed, fan, ""),
        TREND_LOG_POINTS["t_ai_degc"]: [f"{v:.1f}" for v in _degf(df["t_ai_degc"])],
        TREND_LOG_POINTS["rh_ai_pct"]: [f"{v:.1f}" for v in np.round(df["rh_ai_pct"].to_numpy(), 1)],
        TREND_LOG_POINTS["t_oa_degc"]: [f"{v:.1f}" for v in _degf(df["t_oa_degc"])],
        TREND_LOG_POINTS["t_cws_degc"]: [f"{v:.1f}" for v in _degf(df["t_cws_degc"])],
        TREND_LOG_POINTS["oa_fraction"]: [f"{v:.1f}" for v in np.round(100.0 * df["oa_fraction"].to_numpy(), 1)],
    }
    out = pd.DataFrame(cols)
    for column in ("t_ao_degc", "u_v"):
        rows = rng.choice(np.flatnonzero(keep), size=min(n_error_cells, int(keep.sum())), replace=False)
        out.loc[rows, TREND_LOG_POINTS[column]] = "#VALUE!"
    out = out[keep]
    # the fan's change rows that fell into a gap are logged at the first row after it (a COV log catches up)
    fan_col = TREND_LOG_POINTS["fan_on"]
    after_gap = np.flatnonzero(keep & ~np.r_[True, keep[:-1]])
    out.loc[out.index.isin(after_gap), fan_col] = fan[np.intersect1d(after_gap, out.index)]
    out.to_csv(path, index=False)
    return {"path": str(path), "rows": int(keep.sum()), "left_out_t_s": t[~keep]}


def simulate_trend_log(path, days, fault="fouling", seed=0, design="D1", start="2017-07-03 00:00",
                       time_zone="America/New_York", **kw):
    """Simulate the coil in building operation (:func:`~.building.simulate_coil_building`, its weather from
    ``start``'s day of the year) for ``days`` and write it with :func:`write_trend_log`; returns its dict,
    with ``start`` and ``time_zone``."""
    import pandas as pd

    from .building import simulate_coil_building

    day_of_year = pd.Timestamp(start).day_of_year
    record = simulate_coil_building(days, fault=fault, seed=seed, design=design, start_day_of_year=day_of_year)
    info = write_trend_log(record, path, start=start, time_zone=time_zone, seed=seed, **kw)
    return {**info, "start": start, "time_zone": time_zone}
