"""The validation plants (incipient.plants.validation and the plants it lists): balances, twins, fault
direction, reproducibility, closed-loop tracking.  Short runs (a few days) to stay fast."""

import math
import tomllib

import numpy as np
import pytest

from incipient.io.schema import validate_config
from incipient.plants import validation as V
from incipient.plants.coil.building import BuildingOperation, simulate_coil_building
from incipient.plants.heating_zone import (C_WATER_J_KG_K, HeatingZone, ValveOffsetFault, equal_percentage_flow,
                                           simulate_heating_zone)
from incipient.plants.pumped_tank import PumpedTank, PumpWearFault, pump_flow, simulate_pumped_tank
from incipient.plants.room_sensor import SensorDriftFault, WarmAirZone, simulate_room_sensor
from incipient.units import DAY_S, HOUR_S

# faults that start early and grow fast, so that 3-day runs show them
HZ_FAULT = ValveOffsetFault(onset_day=1.0, rate_per_day=0.1)
TANK_FAULT = PumpWearFault(onset_day=1.0, rate_per_day=0.1)
DRIFT = SensorDriftFault(onset_day=1.0, rate_per_day=0.5)


@pytest.fixture(scope="module")
def zone_runs():
    return (simulate_heating_zone(3, fault=HZ_FAULT, seed=4),
            simulate_heating_zone(3, fault=HZ_FAULT, seed=4, fault_free_twin=True))


@pytest.fixture(scope="module")
def tank_runs():
    return (simulate_pumped_tank(3, fault=TANK_FAULT, seed=4),
            simulate_pumped_tank(3, fault=TANK_FAULT, seed=4, fault_free_twin=True))


@pytest.fixture(scope="module")
def sensor_runs():
    return (simulate_room_sensor(3, fault=DRIFT, seed=4),
            simulate_room_sensor(3, fault=DRIFT, seed=4, fault_free_twin=True))


@pytest.fixture(scope="module")
def coil_runs():
    # a Monday and a Tuesday; the leak starts at noon of the Monday and grows 0.2 of travel a day
    kw = dict(fault="valve-leak", seed=4, onset_day=0.5, rate_per_day=0.2)
    return simulate_coil_building(2, **kw), simulate_coil_building(2, fault_free_twin=True, **kw)


def _twin_check(faulty, twin, onset_s, skip=("fault_",)):
    t = faulty["t_s"]
    before = t < onset_s
    for name, v in faulty.columns.items():
        if name.startswith(skip):
            continue
        np.testing.assert_array_equal(v[before], twin[name][before], err_msg=name)
    assert np.all(twin.truth().drop(columns="t_s").to_numpy() == 0.0)
    assert faulty.truth().drop(columns="t_s").to_numpy()[~before].any()


# ------------------------------------------------------------------------------------------ heating zone
def test_heating_zone_energy_balance(zone_runs):
    r, _ = zone_runs
    z = HeatingZone()
    env = z.envelope
    fin = r.metadata["final_state"]
    # stored heat change = integral of (supply water + internal + solar - loss); exact for the Euler steps
    stored = (env.c_air_j_k * (fin["t_room_degc"] - r["t_room_true_degc"][0])
              + env.c_mass_j_k * (fin["t_mass_degc"] - r["t_mass_degc"][0])
              + z.c_rad_j_k * (fin["t_radiator_degc"] - r["t_radiator_degc"][0]))
    flows = np.sum(r["q_water_w"] + r["q_internal_w"] + r["q_solar_w"] - r["q_loss_w"]) * 60.0
    assert stored == pytest.approx(flows, rel=1e-9, abs=1e-3 * np.sum(np.abs(r["q_loss_w"])) * 60.0 * 1e-6)
    # the water heat is m c (T_sup - T_rad) at the minute's start within the radiator's change in a minute
    q0 = r["m_water_kg_s"] * C_WATER_J_KG_K * (r["t_supply_true_degc"] - r["t_radiator_degc"])
    assert np.max(np.abs(r["q_water_w"] - q0)) < 0.25 * 5000.0


def test_valve_characteristic():
    # shut at 0, nominal at 1, increasing; authority 1 gives the inherent equal-percentage curve
    assert equal_percentage_flow(0.0, 50.0, 0.5) == 0.0
    assert equal_percentage_flow(1.0, 50.0, 0.5) == pytest.approx(1.0)
    x = np.linspace(0, 1, 51)
    m = [equal_percentage_flow(v, 50.0, 0.5) for v in x]
    assert np.all(np.diff(m) > 0)
    assert equal_percentage_flow(0.5, 50.0, 1.0) == pytest.approx((50 ** 0.5 - 1) / 49)


def test_heating_zone_steady_loss():
    # with the radiator shut and no gains the envelope loses H (T_air - T_oa), H = 80 + (1/923 + 1/87.6)^-1
    env = HeatingZone().envelope
    assert env.h_total_w_k == pytest.approx(80.0 + 1.0 / (1.0 / 923.0 + 1.0 / 87.6))
    assert 150.0 < env.h_total_w_k < 170.0  # 5 kW at -10/21 degC: the stated design


def test_heating_zone_twin_and_fault_direction(zone_runs):
    r, tw = zone_runs
    _twin_check(r, tw, HZ_FAULT.onset_day * DAY_S)
    after = r["t_s"] >= 1.5 * DAY_S
    # the valve opens more than commanded: the thermostat commands less, or the room runs warmer
    assert np.mean(r["valve_command"][after]) < np.mean(tw["valve_command"][after]) - 0.02
    assert np.mean(r["t_room_true_degc"][after]) >= np.mean(tw["t_room_true_degc"][after])
    np.testing.assert_allclose(r["valve_position"], np.clip(r["valve_command"] + r["fault_valve_offset"], 0, 1))


def test_heating_zone_tracks_set_point(zone_runs):
    r, _ = zone_runs
    h = (r["t_s"] % DAY_S) / HOUR_S
    occupied = (r["t_s"] >= DAY_S) & (h >= 12) & (h < 18)  # after the morning recovery
    err = r["t_room_true_degc"][occupied] - r["t_set_degc"][occupied]
    assert abs(np.mean(err)) < 0.2 and np.mean(np.abs(err)) < 0.3


def test_heating_zone_columns_and_seed(tmp_path, zone_runs):
    r, _ = zone_runs
    assert list(r.measured().columns) == ["t_s", "valve_command", "t_out_degc", "t_supply_degc", "t_room_degc",
                                          "t_set_degc"]
    assert list(r.truth().columns) == ["t_s", "fault_valve_offset"]
    assert np.all(np.diff(r["t_s"]) == 60.0) and r["t_s"][0] == 0.0
    t = r["t_room_degc"]
    assert np.allclose(t * 10, np.round(t * 10))  # 0.1 K resolution
    a = simulate_heating_zone(1, seed=9).save(tmp_path / "a.csv")
    b = simulate_heating_zone(1, seed=9).save(tmp_path / "b.csv")
    c = simulate_heating_zone(1, seed=10).save(tmp_path / "c.csv")
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()


# ------------------------------------------------------------------------------------------ pumped tank
def test_pumped_tank_mass_balance(tank_runs):
    r, _ = tank_runs
    tank = PumpedTank()
    stored = tank.area_m2 * (r.metadata["final_state"]["level_m"] - r["level_true_m"][0])
    flows = np.sum(r["q_pump_m3_s"] - r["q_out_m3_s"] - r["q_spill_m3_s"]) * 60.0
    assert stored == pytest.approx(flows, rel=1e-9, abs=1e-9)


def test_pump_curve_and_steady_state():
    tank = PumpedTank()
    # stated design point: 12 l/s at full speed into 2 m (within 2 %)
    assert pump_flow(1.0, 2.0, tank.shutoff_head_m, tank.static_lift_m, tank.k_total_s2_m5) == pytest.approx(0.012, rel=0.02)
    assert pump_flow(0.3, 2.0, tank.shutoff_head_m, tank.static_lift_m, tank.k_total_s2_m5) == 0.0
    # at a fixed speed and valve the level settles where pump flow = d C_v sqrt(h)
    s, d = 0.6, 0.5
    lo, hi = 0.01, 3.9
    for _ in range(60):  # bisection on the balance
        h = 0.5 * (lo + hi)
        net = pump_flow(s, h, tank.shutoff_head_m, tank.static_lift_m, tank.k_total_s2_m5) - d * tank.c_v_m2_5_s * math.sqrt(h)
        lo, hi = (h, hi) if net > 0 else (lo, h)
    steady = PumpedTank(night_speed=s, day_speed=s, trim=0.0, demand_base=d, demand_peak=0.0)
    r = simulate_pumped_tank(1, fault=None, seed=1, tank=steady, initial_level_m=h)
    # the demand's 10-min fluctuation (std 0.05) moves the level a few centimetres about the balance
    assert abs(np.mean(r["level_true_m"]) - h) < 0.08


def test_pumped_tank_twin_and_fault_direction(tank_runs):
    r, tw = tank_runs
    _twin_check(r, tw, TANK_FAULT.onset_day * DAY_S)
    after = r["t_s"] >= 2.0 * DAY_S
    assert np.mean(r["level_true_m"][after]) < np.mean(tw["level_true_m"][after]) - 0.1
    # the truth columns agree: flow loss = w q_healthy, and the speed equivalent loses the same flow
    tank = PumpedTank()
    k = np.flatnonzero(after)[::97]
    for i in k:
        s, h, w = r["pump_speed"][i], r["level_true_m"][i], r["fault_pump_wear"][i]
        q = pump_flow(s, h, tank.shutoff_head_m, tank.static_lift_m, tank.k_total_s2_m5)
        q_eq = pump_flow(s - r["fault_pump_speed_equivalent"][i], h, tank.shutoff_head_m, tank.static_lift_m,
                         tank.k_total_s2_m5)
        assert q_eq == pytest.approx((1 - w) * q, rel=1e-9)
        assert r["fault_pump_flow_loss_m3_s"][i] == pytest.approx(w * q, rel=0.02)


def test_pumped_tank_level_control_tracks():
    kw = dict(days=2, fault=TANK_FAULT, seed=3, control="level")
    r, tw = simulate_pumped_tank(**kw), simulate_pumped_tank(fault_free_twin=True, **kw)
    late = r["t_s"] >= 0.25 * DAY_S
    assert np.mean(np.abs(r["level_true_m"][late] - PumpedTank().level_set_m)) < 0.05
    after = r["t_s"] >= 1.5 * DAY_S
    assert np.mean(r["pump_speed"][after]) > np.mean(tw["pump_speed"][after]) + 0.01  # the controller makes up


# ------------------------------------------------------------------------------------------ room sensor
def test_room_sensor_energy_balance(sensor_runs):
    r, _ = sensor_runs
    env = WarmAirZone().envelope
    fin = r.metadata["final_state"]
    stored = (env.c_air_j_k * (fin["t_room_degc"] - r["t_room_true_degc"][0])
              + env.c_mass_j_k * (fin["t_mass_degc"] - r["t_mass_degc"][0]))
    flows = np.sum(r["q_supply_w"] + r["q_internal_w"] + r["q_solar_w"] - r["q_loss_w"]) * 60.0
    assert stored == pytest.approx(flows, rel=1e-9)


def test_room_sensor_drift_is_in_the_reading_only(sensor_runs):
    r, tw = sensor_runs
    _twin_check(r, tw, DRIFT.onset_day * DAY_S)
    np.testing.assert_array_equal(r["t_room_true_degc"], tw["t_room_true_degc"])  # no feedback
    diff = r["t_room_degc"] - r["t_sensor_true_degc"] - r["fault_sensor_drift_k"]
    assert abs(np.mean(diff)) < 0.01 and np.std(diff) < 0.06  # noise 0.05 K + rounding 0.1/sqrt(12)
    t = r["t_room_degc"]
    assert np.allclose(t * 10, np.round(t * 10))
    last = r["t_s"] >= 2.5 * DAY_S
    assert np.mean(r["t_room_degc"][last] - tw["t_room_degc"][last]) == pytest.approx(np.mean(r["fault_sensor_drift_k"][last]), abs=0.02)


# ------------------------------------------------------------------------------------------ coil in a building
def test_coil_building_schedule_and_log(coil_runs):
    r, _ = coil_runs
    t = r["t_s"]
    assert t[0] == 60.0 and np.all(np.diff(t) == 60.0)
    h = (t % DAY_S) / HOUR_S  # the boundary conditions of the row at t are those at t
    fan = r["fan_on"] > 0
    np.testing.assert_array_equal(fan, (h >= 6) & (h < 19))  # Monday and Tuesday
    assert np.all(r["m_air_desired_kg_s"][~fan] == 0.0) and np.all(r["u_v"][~fan] == 0.0)
    assert np.all(r["m_air_desired_kg_s"][fan] >= 0.45 * 4.0 - 1e-9)
    for c in ("t_ao_degc", "t_ai_degc", "t_oa_degc"):
        assert np.allclose(r[c] * 10, np.round(r[c] * 10)), c
    assert np.mean(r["t_aod_degc"][fan] <= 12.85) > 0.5  # held near 12.8 degC most of the day


def test_coil_building_tracks_and_economiser_shuts_valve(coil_runs):
    _, tw = coil_runs
    fan = tw["fan_on"] > 0
    active = fan & (tw["u_v"] > 0.5)
    assert active.sum() > 100
    assert np.mean(np.abs(tw["t_ao_true_degc"][active] - tw["t_aod_degc"][active])) < 0.5
    # economiser mixing to the set point less its dead band: the cooling valve stays shut
    econ = fan & (tw["oa_fraction"] > BuildingOperation().min_oa + 0.01) & (tw["oa_fraction"] < 0.99)
    if econ.any():
        assert np.mean(tw["u_v"][econ] < 0.1) > 0.9


def test_coil_building_twin_and_leak_direction(coil_runs):
    r, tw = coil_runs
    _twin_check(r, tw, 0.5 * DAY_S)
    after = (r["t_s"] >= 1.0 * DAY_S) & (r["fan_on"] > 0)
    # a leaking valve passes chilled water the command did not ask for: the PI commands less
    assert np.mean(r["u_v"][after]) < np.mean(tw["u_v"][after]) - 0.1
    np.testing.assert_allclose(r["fault_valve_offset_v"], 10 * r["fault_actuator_offset"])


# ------------------------------------------------------------------------------------------ the registry
def test_registry_configs_match_the_plants():
    assert set(V.plant_names()) == {"heating-zone", "heating-zone-command", "pumped-tank", "room-sensor",
                                    "coil-building", "coil-building-leak", "coil-building-leak-command",
                                    "heating-coil-capacity"}
    for name in V.plant_names():
        path = V.example_config(name)
        cfg = validate_config(tomllib.loads(path.read_text()), str(path))
        rec = V.simulate(name, 0.25 if name.startswith("coil") else 1, seed=2)
        measured = set(rec.measured().columns)
        used = {a.column for a in cfg.antecedents} | {cfg.output}
        assert used <= measured, name
        assert cfg.fault.column in measured | {"output"}
        assert cfg.truth.column in rec.truth().columns
        assert cfg.sample_time_s == float(np.diff(rec["t_s"][:2])[0])
        assert not (set(rec.truth_names) & measured)


def test_registry_twin_and_errors():
    a = V.simulate("room-sensor", 0.5, seed=1, fault=False)
    assert a.metadata["fault_free_twin"] and np.all(a["fault_sensor_drift_k"] == 0.0)
    with pytest.raises(ValueError, match="unknown validation plant"):
        V.simulate("boiler", 1)
    with pytest.raises(TypeError):
        simulate_heating_zone(1, fault="offset")
    with pytest.raises(ValueError, match="whole number"):
        simulate_pumped_tank(1.0001)
