"""Validation plants: simulated buildings and process units with known faults, written to test the fault
estimator on data it was not tuned to (``docs/validation-plants.md``).

This module holds what the plants share and one entry point over them:

- :class:`PlantRecord`: the columns of one run (measured columns apart from the ``fault_*`` truth),
  its metadata, :meth:`~PlantRecord.measured` and :meth:`~PlantRecord.truth`;
- :class:`Weather`: outdoor dry-bulb temperature (seasonal and daily swing plus a random synoptic part)
  and global horizontal irradiance (sun position and a random daily clearness);
- :class:`Occupancy`: a weekday office schedule with a random daily attendance;
- :func:`sensor_reading`: noise and quantisation as a trend log holds them;
- :data:`PLANTS`, :func:`simulate`, :func:`example_config`: the plants by name.

Time ``t_s`` counts seconds from midnight of the first day, a Monday, of day of year
``start_day_of_year``; there is no calendar date.  Every run draws all its randomness up front from
streams spawned from its ``seed`` in a fixed order, so a run with the fault and its fault-free twin (same
seed) see the same weather, occupancy, operation and sensor noise.
"""

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validate import in_range, non_negative, positive
from ..faults import Ramp
from ..results import SimulatedRecord
from ..units import DAY_S, HOUR_S

__all__ = ["PlantRecord", "Weather", "Occupancy", "GrowingFault", "sensor_reading", "random_streams", "first_order_lag",
           "ar1", "held_trims", "choose_fault", "PLANTS", "simulate", "example_config", "plant_names", "STREAMS"]

#: the random streams of every validation run, in ``SeedSequence.spawn`` order (a plant that does not use
#: one still spawns it, so the order never depends on the plant's options)
STREAMS = ("weather", "occupancy", "operation", "noise")


def random_streams(seed):
    """Dict stream name -> ``numpy.random.Generator`` of :data:`STREAMS`, spawned from ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {seed!r}")
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, np.random.SeedSequence(int(seed)).spawn(len(STREAMS)))}


def sensor_reading(value, noise, resolution):
    """What a trend log stores: ``value + noise`` rounded to a multiple of ``resolution`` (0: no rounding).

    Parameters
    ----------
    value : ndarray
        The true quantity at the sensor (after its own lag, if any).
    noise : ndarray or float
        Additive noise, drawn by the caller from its noise stream.
    resolution : float
        Quantisation step of the reading in the value's units (0.1 K for building-automation temperatures).
    """
    v = np.asarray(value, dtype=float) + noise
    if resolution > 0.0:
        v = np.round(v / resolution) * resolution
    return v


def grid(days, step_s):
    """(n, t_s) of a run of ``days`` sampled every ``step_s``: rows at 0, step_s, ..., before days * DAY_S."""
    positive("days", days)
    n = int(round(days * DAY_S / positive("step_s", step_s)))
    if n < 2 or abs(n * step_s - days * DAY_S) > 1e-6 * step_s:
        raise ValueError(f"days={days!r} must be a whole number of samples of {step_s!r} s (at least 2)")
    return n, np.arange(n) * float(step_s)


def ar1(n, a, sigma, rng):
    """n values of a stationary AR(1) (an Ornstein-Uhlenbeck process sampled exactly): x' = a x + sigma
    sqrt(1 - a^2) xi, x0 ~ N(0, sigma^2); ``n`` standard normals drawn from ``rng``."""
    xi = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = sigma * xi[0]
    c = sigma * np.sqrt(1.0 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + c * xi[k]
    return x


def held_trims(t_s, size, rng):
    """An operator's trim at the times ``t_s``: uniform in +-``size``, each held 1-4 h (the hold, then the
    level, drawn from ``rng`` in turn until the record is covered)."""
    ends, levels = [0.0], []
    while ends[-1] <= t_s[-1]:
        ends.append(ends[-1] + HOUR_S * (1.0 + 3.0 * rng.random()))
        levels.append(size * (2.0 * rng.random() - 1.0))
    return np.asarray(levels)[np.searchsorted(np.asarray(ends[1:]), t_s, side="right")]


def first_order_lag(x, a, x0, before=False):
    """First-order lag y' = a y + (1 - a) x of the held samples ``x`` from ``y = x0`` (exact for an input
    held over each step when a = exp(-dt/tau); ``a`` a scalar or one value per step).  Returns the values
    after each step, or (``before``) at the start of each step."""
    a = np.broadcast_to(np.asarray(a, dtype=float), np.shape(x))
    out = np.empty(len(x))
    acc = float(x0)
    for k in range(len(x)):
        if before:
            out[k] = acc
        acc = a[k] * acc + (1.0 - a[k]) * x[k]
        if not before:
            out[k] = acc
    return out


@dataclass(frozen=True)
class GrowingFault:
    """An incipient fault growing at ``rate_per_day`` (fault units per day) from ``onset_day``; each plant
    subclasses it with its own units and defaults."""

    onset_day: float = 5.0
    rate_per_day: float = 0.005

    def __post_init__(self):
        non_negative("onset_day", self.onset_day)
        finite = np.isfinite(self.rate_per_day)
        if not finite:
            raise ValueError(f"rate_per_day must be finite, got {self.rate_per_day!r}")

    def value(self, t_s):
        """Fault size at the times ``t_s`` (s)."""
        return Ramp(self.rate_per_day / DAY_S, self.onset_day * DAY_S).value(t_s)

    @staticmethod
    def share_below_one(share, name, of):
        """``share`` (a fraction lost), refused where it reaches 1: the whole ``of`` lost."""
        if np.any(share >= 1.0):
            raise ValueError(f"{name} reaches {float(np.max(share)):.3g} (>= 100 % of {of}); shorten the run or "
                             "lower rate_per_day")
        return share


def choose_fault(fault, fault_free_twin, cls):
    """The fault of a run: None for a twin or ``fault`` None/False, ``cls()`` for True, else ``fault``
    itself, which must be a ``cls``."""
    if fault_free_twin or fault is None or fault is False:
        return None
    if fault is True:
        return cls()
    if not isinstance(fault, cls):
        raise TypeError(f"fault must be True, None or a {cls.__name__}, got {fault!r}")
    return fault


@dataclass(frozen=True)
class Weather:
    """Outdoor air temperature and solar irradiance.

    Dry bulb (degC)::

        T_oa(t) = mean - annual cos(2 pi (doy(t) - coldest_doy) / 365) - daily cos(2 pi (h(t) - 15) / 24) + x(t)

    with ``x`` an Ornstein-Uhlenbeck process (the passing weather systems) of standard deviation
    ``synoptic_std_k`` and correlation time ``synoptic_tau_s``, drawn hourly and interpolated linearly.
    Defaults: a temperate central-European climate (annual mean 10.5 degC, January 2 degC, July 19 degC,
    diurnal range 7 K; DWD 1991-2020 normals of Frankfurt rounded).  The daily swing shrinks on cloudy days
    (scaled by 0.4 + 0.6 clearness).

    Global horizontal irradiance (W/m^2): G = 1000 clearness sin(alpha)^1.15 when the sun is up, the sun's
    elevation alpha from the latitude, the declination delta = 23.45 deg sin(2 pi (284 + doy) / 365)
    (Cooper 1969) and the hour angle (solar time = clock time); the clear-sky form is Meinel's air-mass
    fit simplified to 1000 W/m^2 at zenith.  Clearness is drawn once a day (uniform 0.2-1, AR(1) from day
    to day with coefficient 0.5).
    """

    mean_degc: float = 10.5
    annual_amplitude_k: float = 8.5
    coldest_day_of_year: float = 15.0
    daily_amplitude_k: float = 3.5
    synoptic_std_k: float = 2.5
    synoptic_tau_s: float = 2.0 * DAY_S
    latitude_deg: float = 50.0

    def __post_init__(self):
        non_negative("annual_amplitude_k", self.annual_amplitude_k)
        non_negative("daily_amplitude_k", self.daily_amplitude_k)
        non_negative("synoptic_std_k", self.synoptic_std_k)
        positive("synoptic_tau_s", self.synoptic_tau_s)
        in_range("latitude_deg", self.latitude_deg, -66.0, 66.0)

    def draw(self, t_s, start_day_of_year, rng):
        """(T_oa degC, G W/m^2, clearness) at the times ``t_s`` (s from midnight of day ``start_day_of_year``),
        drawing from ``rng`` (hourly synoptic values first, then the daily clearness)."""
        t_s = np.asarray(t_s, dtype=float)
        n_days = int(np.ceil((t_s[-1] + 1.0) / DAY_S)) + 1
        hours = np.arange(n_days * 24 + 1) * HOUR_S
        synoptic = np.interp(t_s, hours, ar1(hours.size, np.exp(-HOUR_S / self.synoptic_tau_s),
                                             self.synoptic_std_k, rng))
        u = rng.random(n_days)
        clear_day = np.empty(n_days)
        clear_day[0] = u[0]
        for d in range(1, n_days):
            clear_day[d] = 0.5 * clear_day[d - 1] + 0.5 * u[d]
        clearness = 0.2 + 0.8 * clear_day[(t_s // DAY_S).astype(int)]
        doy = start_day_of_year + t_s / DAY_S
        hour = (t_s % DAY_S) / HOUR_S
        t_oa = (self.mean_degc - self.annual_amplitude_k * np.cos(2 * np.pi * (doy - self.coldest_day_of_year) / 365.0)
                - self.daily_amplitude_k * (0.4 + 0.6 * clearness) * np.cos(2 * np.pi * (hour - 15.0) / 24.0)
                + synoptic)
        decl = np.radians(23.45) * np.sin(2 * np.pi * (284.0 + doy) / 365.0)
        lat = np.radians(self.latitude_deg)
        sin_alt = np.sin(lat) * np.sin(decl) + np.cos(lat) * np.cos(decl) * np.cos(np.radians(15.0 * (hour - 12.0)))
        ghi = 1000.0 * clearness * np.clip(sin_alt, 0.0, None) ** 1.15
        return t_oa, ghi, clearness


@dataclass(frozen=True)
class Occupancy:
    """Office occupancy: weekdays (days 0-4 of each week; t = 0 is a Monday) from ``start_h`` to ``end_h``,
    a daily attendance fraction uniform in ``attendance`` (holidays, part-time work), nobody at weekends."""

    start_h: float = 8.0
    end_h: float = 18.0
    attendance: tuple = (0.5, 1.0)

    def __post_init__(self):
        in_range("start_h", self.start_h, 0.0, 24.0)
        in_range("end_h", self.end_h, self.start_h, 24.0)
        lo, hi = self.attendance
        in_range("attendance[0]", lo, 0.0, 1.0)
        in_range("attendance[1]", hi, lo, 1.0)

    @staticmethod
    def weekday(t_s):
        """True on Monday-Friday."""
        return (np.asarray(t_s) // DAY_S).astype(int) % 7 < 5

    @staticmethod
    def hour(t_s):
        return (np.asarray(t_s, dtype=float) % DAY_S) / HOUR_S

    def scheduled(self, t_s, lead_h=0.0, lag_h=0.0):
        """True on weekdays from ``start_h - lead_h`` to ``end_h + lag_h`` (a plant's operating hours)."""
        h = self.hour(t_s)
        return self.weekday(t_s) & (h >= self.start_h - lead_h) & (h < self.end_h + lag_h)

    def draw(self, t_s, rng):
        """Fraction of the design occupants present at ``t_s`` (0 out of hours), one attendance a day."""
        n_days = int(np.ceil((np.asarray(t_s)[-1] + 1.0) / DAY_S)) + 1
        lo, hi = self.attendance
        daily = lo + (hi - lo) * rng.random(n_days)
        return np.where(self.scheduled(t_s), daily[(np.asarray(t_s) // DAY_S).astype(int)], 0.0)


@dataclass(frozen=True)
class PlantRecord(SimulatedRecord):
    """One run of a validation plant.

    ``columns``: name -> 1-D array, ``t_s`` first, units in the names; ``measured``: the names a
    monitoring system would log (``t_s`` included); every ``fault_*`` column is ground truth; the other
    columns are true internal states kept for checks.  ``metadata``: the plant, its parameters, the fault,
    the seed and whether it is a fault-free twin.
    """

    columns: dict
    measured_names: tuple
    metadata: dict = field(default_factory=dict)

    def _metadata(self):
        return {**self.metadata, "measured": list(self.measured_names)}

    @classmethod
    def _from_table(cls, df, meta):
        meta = {k: v for k, v in meta.items() if k not in ("kind", "version")}
        measured = tuple(meta.pop("measured", ()))
        return cls({c: df[c].to_numpy() for c in df.columns}, measured, meta)

    @property
    def truth_names(self):
        return tuple(c for c in self.columns if c.startswith("fault_"))

    def measured(self):
        """DataFrame of the measured columns (what a trend log holds: no truth, no internal states)."""
        import pandas as pd

        return pd.DataFrame({c: self.columns[c] for c in self.measured_names})

    def truth(self):
        """DataFrame of ``t_s`` and the ``fault_*`` ground-truth columns."""
        import pandas as pd

        return pd.DataFrame({c: self.columns[c] for c in ("t_s", *self.truth_names)})


# ---------------------------------------------------------------------------------------------- registry
#: plant name -> (module, function, example config file, one line); the modules load on first use
PLANTS = {
    "heating-zone": ("incipient.plants.heating_zone", "simulate_heating_zone", "heating-zone.toml",
                     "hot-water heating zone, PI thermostat, valve offset growing from day 5 (60 s)"),
    "heating-zone-command": ("incipient.plants.heating_zone", "simulate_heating_zone", "heating-zone-command.toml",
                             "the heating zone modelled from its thermostat's command (closed loop), valve offset"),
    "pumped-tank": ("incipient.plants.pumped_tank", "simulate_pumped_tank", "pumped-tank.toml",
                    "pumped tank, daily demand, open-loop pump speed, impeller wear (60 s)"),
    "room-sensor": ("incipient.plants.room_sensor", "simulate_room_sensor", "room-sensor.toml",
                    "warm-air heated zone whose temperature sensor drifts, 0.1 K trend log (60 s)"),
    "coil-building": ("incipient.plants.coil.building", "simulate_coil_building", "coil-building.toml",
                      "AHU cooling coil in building operation, air-side fouling (60 s)"),
    "coil-building-leak": ("incipient.plants.coil.building", "simulate_coil_building", "coil-building-leak.toml",
                           "AHU cooling coil in building operation, valve offset (leak) growing (60 s)"),
    "coil-building-leak-command": ("incipient.plants.coil.building", "simulate_coil_building",
                                   "coil-building-leak-command.toml",
                                   "the AHU cooling coil with the leak, modelled from its valve command (closed loop)"),
    "heating-coil-capacity": ("incipient.plants.heating_coil_capacity", "simulate_heating_coil_capacity",
                              "heating-coil-capacity.toml",
                              "AHU heating coil, the valve's flow capacity falling (a gain fault), daily load (60 s)"),
}

_FAULTS = {"coil-building": "fouling", "coil-building-leak": "valve-leak", "coil-building-leak-command": "valve-leak"}


def plant_names():
    """The registered plant names."""
    return tuple(PLANTS)


def _entry(name):
    if name not in PLANTS:
        raise ValueError(f"unknown validation plant {name!r}; known: {', '.join(PLANTS)}")
    return PLANTS[name]


def simulate(name, days, seed=0, fault=True, **options):
    """Run plant ``name`` for ``days`` with its default fault (``fault=True``) or as its fault-free twin
    (``fault=False``: the same seed, weather, occupancy, operation and noise, no fault).  ``options`` go
    to the plant's function.  Returns a :class:`PlantRecord`."""
    module, func, _, _ = _entry(name)
    fn = getattr(importlib.import_module(module), func)
    if name in _FAULTS:
        options.setdefault("fault", _FAULTS[name])
    return fn(days, seed=seed, fault_free_twin=not fault, **options)


def example_config(name):
    """Path of the example model configuration (TOML) of plant ``name``: ``examples/validation/<file>``
    of a source checkout."""
    path = Path(__file__).resolve().parents[3] / "examples" / "validation" / _entry(name)[2]
    return path
