import json

import numpy as np
import psychrolib
import pytest
from dataclasses import replace

from incipient.faults import Ramp
from incipient.kernels.coil import CP_WATER
from incipient.plants.coil import (DESIGNS, ActuatorFault, AirFlowSchedule, Coil, CoilFaults, CoilState,
                                   CoolingCoilSubsystem, FoulingFault, InletConditions, SensorFault,
                                   SetPointSchedule, read_record)
from incipient.plants.coil.faults import SECONDS_PER_YEAR
from incipient.plants.coil.psychrometrics import saturation_tables

psychrolib.SetUnitSystem(psychrolib.SI)
DAY = 86_400.0


def _sm21():
    # Mitchell & Braun (2012) example SM-2-1, as used by the Modelica Buildings library's validation
    return Coil(m_air_nom_kg_s=2.646, m_water_nom_kg_s=3.78, ha_air_nom_w_k=9495.5, ha_water_nom_w_k=9495.5)


@pytest.mark.parametrize("w_ai, reference_w", [(0.0035383, 44_200.0), (0.01765, 82_700.0)])
def test_mitchell_braun_sm_2_1_duty(w_ai, reference_w):
    out = _sm21().steady_state(2.646, 3.78, 26.7, w_ai, 5.6)
    assert abs(out["q_w"] / reference_w - 1.0) < 0.02  # measured 44.62 kW (+0.9 %), 82.73 kW (+0.04 %)
    assert out["wet"] == (w_ai > 0.01)


@pytest.mark.parametrize("design", ["D1", "D3", "D8"])
@pytest.mark.parametrize("x", [0.05, 0.3, 1.0])
def test_steady_air_and_water_side_duties_agree(design, x):
    s = CoolingCoilSubsystem(design).steady_state(x)
    h_in = psychrolib.GetMoistAirEnthalpy(s["t_ai_degc"], s["w_ai"])
    h_out = psychrolib.GetMoistAirEnthalpy(s["t_ao_degc"], s["w_ao"])
    q_air = s["m_air_kg_s"] * (h_in - h_out)
    q_water = s["m_water_kg_s"] * CP_WATER * (s["t_wo_degc"] - s["t_cws_degc"])
    assert abs(q_air / q_water - 1.0) < 0.005
    # and the outlet air is physical: not supersaturated, not colder than the water
    assert s["w_ao"] <= psychrolib.GetSatHumRatio(s["t_ao_degc"], 101_325.0) * (1 + 1e-3)
    assert s["t_ao_degc"] > s["t_cws_degc"]


def test_saturation_tables_match_psychrolib():
    tab = saturation_tables()
    from incipient.kernels.coil import h_sat, t_sat, w_sat
    for t in (-5.0, 0.37, 7.123, 15.0, 29.99, 45.5):
        assert h_sat(t, tab.grid, tab.h_sat) == pytest.approx(psychrolib.GetSatAirEnthalpy(t, 101_325.0), rel=1e-5)
        assert w_sat(t, tab.grid, tab.w_sat) == pytest.approx(psychrolib.GetSatHumRatio(t, 101_325.0), rel=1e-5)
        assert t_sat(psychrolib.GetSatAirEnthalpy(t, 101_325.0), tab.grid, tab.t_of_h) == pytest.approx(t, abs=2e-3)


@pytest.mark.parametrize("design", list(DESIGNS))
def test_valve_nonlinearity(design):
    s = CoolingCoilSubsystem(design)
    closed, half, full = (s.steady_state(x)["t_ao_degc"] for x in (0.0, 0.5, 1.0))
    assert closed - half > half - full > 0  # D1: 13.3 K over the first half, 7.4 K over the second


def _step_63(sub, a, b):
    n = 360
    vals = tuple(np.r_[a, np.full(n - 1, b)])
    r = sub.simulate(n * 10.0, SetPointSchedule(values=vals), state=sub.initial_state(a))
    frac = (r["t_ao_true_degc"] - a) / (b - a)
    return r["t_s"][np.argmax(frac >= 1 - np.exp(-1))] - 10.0, frac.max() - 1.0


@pytest.mark.parametrize("a, b", [(18.0, 22.0), (22.0, 18.0), (13.0, 15.0), (24.0, 20.0)])
def test_d1_closed_loop_dominant_time_constant(a, b):
    t63, overshoot = _step_63(CoolingCoilSubsystem("D1"), a, b)
    assert 60.0 <= t63 <= 150.0  # measured 70, 70, 90, 100 s
    assert overshoot < 0.05


def test_fouling_lowers_air_flow_and_capacity():
    sub = CoolingCoilSubsystem("D1")
    rec = sub.simulate(2 * DAY, faults=CoilFaults(fouling=FoulingFault(Ramp(0.12 / DAY))), seed=1)
    ratio = rec["m_air_kg_s"] / 4.0
    np.testing.assert_allclose(1.0 - ratio, rec["fault_air_flow_reduction"], atol=1e-12)
    np.testing.assert_allclose(rec["fault_air_flow_reduction"][-1], 0.24, atol=1e-6)
    full = sub.steady_state(1.0)["q_w"]
    fouled = sub.steady_state(1.0, m_air_kg_s=4.0 * 0.76)["q_w"]
    assert fouled < 0.95 * full
    f = FoulingFault(ua_loss_at_reference=0.1)
    red, factor = f.trajectory(np.array([0.0, SECONDS_PER_YEAR]))
    np.testing.assert_allclose(red, [0.0, 0.12])
    c = sub.design.coil
    ha = c.ha_air_nom_w_k * factor[1]  # the air-side conductance has lost the configured 10 %
    assert ha == pytest.approx(0.9 * c.ha_air_nom_w_k, rel=1e-12)
    with_loss = c.steady_state(4.0 * 0.88, sub.steady_state(1.0)["m_water_kg_s"], 32.0,
                               sub.steady_state(1.0)["w_ai"], 6.0, ua_air_factor=factor[1])["q_w"]
    assert with_loss < sub.steady_state(1.0, m_air_kg_s=4.0 * 0.88)["q_w"]


def test_d3_differs_from_d1():
    d1, d3 = CoolingCoilSubsystem("D1"), CoolingCoilSubsystem("D3")
    diff = [abs(d1.steady_state(x)["t_ao_degc"] - d3.steady_state(x)["t_ao_degc"]) for x in np.linspace(0, 1, 11)]
    assert max(diff) > 2.0


def _split_case():
    """D1 with every random input (set point, air flow, sensor noise) and time-dependent faults."""
    faults = CoilFaults(fouling=FoulingFault(Ramp(0.12 / (5 * DAY)), ua_loss_at_reference=0.1),
                        actuator=ActuatorFault(offset=Ramp(0.05 / DAY), start_s=0.3 * DAY),
                        sensor=SensorFault(bias_k=0.5, drift_k_per_day=0.2, noise_std_k=0.05, start_s=0.2 * DAY))
    return CoolingCoilSubsystem("D1"), dict(faults=faults, seed=5, air_flow=AirFlowSchedule(0.6, 1.05))


def _assert_same_run(pieces, whole):
    assert whole["t_aod_degc"].std() > 3.0 and whole["m_air_desired_kg_s"].std() > 0.1  # random inputs move
    assert np.ptp(whole["fault_sensor_offset_k"]) > 0.5
    for col in whole.columns:
        assert np.array_equal(np.concatenate([p[col] for p in pieces]), whole[col]), col
    assert pieces[-1].final_state.to_dict() == whole.final_state.to_dict()


def test_split_run_equals_whole_run():
    """Two pieces split inside a set-point hold (not on a day) are bit for bit the one run."""
    sub, kw = _split_case()
    whole = sub.simulate(1.5 * DAY, **kw)
    a = sub.simulate(47_770.0, **kw)
    b = sub.simulate(1.5 * DAY - 47_770.0, **kw, state=a.final_state)
    assert b.metadata["rng_from_state"] and not a.metadata["rng_from_state"]
    assert a["t_aod_degc"][-1] == b["t_aod_degc"][0] and a["m_air_desired_kg_s"][-1] == b["m_air_desired_kg_s"][0]
    _assert_same_run([a, b], whole)
    # the old behaviour (generators re-seeded, a fresh hold at each call) shows up in the set point
    fresh = sub.simulate(1.5 * DAY - 47_770.0, **kw, state=replace(a.final_state, rng=None, schedules=None))
    assert not np.array_equal(fresh["t_aod_degc"], b["t_aod_degc"])


def test_many_random_pieces_equal_whole_run():
    sub, kw = _split_case()
    n = 12_960  # 1.5 days of 10 s steps
    whole = sub.simulate(n * 10.0, **kw, chunk_s=DAY)
    cuts = np.sort(np.random.default_rng(3).choice(np.arange(1, n), 9, replace=False))
    pieces, state = [], None
    for i, steps in enumerate(np.diff(np.r_[0, cuts, n])):
        pieces.append(sub.simulate(steps * 10.0, **kw, state=state, chunk_s=600.0 * (i + 1)))
        state = pieces[-1].final_state
    _assert_same_run(pieces, whole)


def test_state_round_trips_through_json():
    sub, kw = _split_case()
    whole = sub.simulate(DAY, **kw)
    a = sub.simulate(0.4 * DAY, **kw)
    saved = json.dumps(a.final_state.to_dict())
    restored = CoilState.from_dict(json.loads(saved))
    assert restored.to_dict() == a.final_state.to_dict()
    b = sub.simulate(0.6 * DAY, **{**kw, "seed": 99}, state=restored)  # the state's streams win over the seed
    _assert_same_run([a, b], whole)


def test_state_without_streams_seeds_from_seed():
    """A state holding only the plant (initial_state, or an old saved one) starts the streams from seed."""
    sub, kw = _split_case()
    rest = sub.initial_state(20.0)
    assert rest.rng is None and rest.t_s == 0.0
    r1 = sub.simulate(0.2 * DAY, **kw, state=rest)
    r2 = sub.simulate(0.2 * DAY, **kw, state=CoilState.from_dict({"values": list(rest.values)}))
    r3 = sub.simulate(0.2 * DAY, **{**kw, "seed": 6}, state=rest)
    np.testing.assert_array_equal(r1["t_aod_degc"], r2["t_aod_degc"])
    assert not np.array_equal(r1["t_aod_degc"], r3["t_aod_degc"])
    np.testing.assert_allclose(r1["t_s"], 10.0 * np.arange(1, len(r1) + 1))


@pytest.mark.parametrize("schedule", [SetPointSchedule(), AirFlowSchedule(0.3, 1.2, hold_s=(10.0, 25.0))])
def test_schedule_draw_continues_across_calls(schedule):
    t = 10.0 * np.arange(1, 20_001)
    rng_one = np.random.default_rng(1)
    one, phase_one = schedule.draw(t, rng_one)
    rng, phase, parts = np.random.default_rng(1), None, []
    for piece in np.split(t, [1, 2, 57, 3000, 3001, 19_999]):
        v, phase = schedule.draw(piece, rng, phase)
        parts.append(v)
    assert np.array_equal(np.concatenate(parts), one) and phase == phase_one
    assert rng.bit_generator.state == rng_one.bit_generator.state  # left just after the last hold drawn
    np.testing.assert_array_equal(schedule.sample(t, np.random.default_rng(1)), one)
    lo, hi = (12.0, 30.0) if isinstance(schedule, SetPointSchedule) else (0.3, 1.2)
    assert lo <= one.min() and one.max() <= hi and np.unique(one).size > 10


def test_same_seed_same_file_and_metadata(tmp_path):
    sub = CoolingCoilSubsystem("D2")
    faults = CoilFaults(fouling=FoulingFault(), sensor=SensorFault(noise_std_k=0.05))
    p1 = sub.simulate(DAY, faults=faults, seed=7).save(tmp_path / "a.parquet")
    p2 = sub.simulate(DAY, faults=faults, seed=7).save(tmp_path / "b.parquet")
    p3 = sub.simulate(DAY, faults=faults, seed=8).save(tmp_path / "c.parquet")
    assert p1.read_bytes() == p2.read_bytes() != p3.read_bytes()
    df, meta = read_record(p1)
    assert meta["design"] == "D2" and meta["seed"] == 7 and "FoulingFault" in meta["faults"]["fouling"]
    assert "version" in meta and {"t_ao_degc", "m_air_kg_s", "u_v", "fault_air_flow_reduction"} <= set(df.columns)
    csv = sub.simulate(DAY, faults=faults, seed=7).save(tmp_path / "a.csv")
    df_csv, meta_csv = read_record(csv)
    assert meta_csv["seed"] == 7
    np.testing.assert_allclose(df_csv["t_ao_degc"], df["t_ao_degc"], rtol=1e-9)


def test_actuator_and_sensor_faults():
    sub = CoolingCoilSubsystem("D1")
    stuck = sub.simulate(DAY, faults=CoilFaults(actuator=ActuatorFault(stuck_at=0.3, start_s=3600.0)), seed=2)
    after = stuck["t_s"] > 3600.0
    np.testing.assert_allclose(stuck["valve_position"][after], 0.3)
    drift = sub.simulate(DAY, faults=CoilFaults(actuator=ActuatorFault(offset=Ramp(0.1 / DAY))), seed=2)
    np.testing.assert_allclose(drift["fault_actuator_offset"][-1], 0.1, rtol=1e-9)
    biased = sub.simulate(DAY, faults=CoilFaults(sensor=SensorFault(bias_k=1.0)), seed=2)
    late = biased["t_s"] > 3 * 3600.0
    # the loop holds the reading on the set point, so the true outlet runs 1 K cold
    err_true = biased["t_ao_true_degc"][late] - biased["t_aod_degc"][late]
    assert np.median(err_true) == pytest.approx(-1.0, abs=0.1)
    rev = sub.simulate(DAY, faults=CoilFaults(actuator=ActuatorFault(reversed=True)), seed=2)
    assert np.sqrt(np.mean((rev["t_ao_degc"] - rev["t_aod_degc"]) ** 2)) > 3.0  # a reversed loop cannot track


def test_bad_inputs_name_the_value():
    with pytest.raises(ValueError, match="unknown design 'D10'"):
        CoolingCoilSubsystem("D10")
    with pytest.raises(ValueError, match="m_air_nom_kg_s"):
        Coil(m_air_nom_kg_s=-1.0, m_water_nom_kg_s=3.0, ha_air_nom_w_k=1e4, ha_water_nom_w_k=1e4)
    with pytest.raises(ValueError, match="t_cws_degc = 35.0 must be below t_ai_degc"):
        InletConditions(t_cws_degc=35.0)
    with pytest.raises(ValueError, match="rh_ai_pct must lie in \\[0, 100\\]"):
        InletConditions(rh_ai_pct=120.0)
    with pytest.raises(ValueError, match=">= 100 %"):
        CoolingCoilSubsystem().simulate(3 * DAY, faults=CoilFaults(fouling=FoulingFault(Ramp(0.5 / DAY))))
    with pytest.raises(ValueError, match="set point 35.0 degC at row 2"):
        SetPointSchedule(values=(20.0, 21.0, 35.0))
    with pytest.raises(ValueError, match="hi_degc = 31"):
        SetPointSchedule(hi_degc=31.0)
    with pytest.raises(ValueError, match="one value per output step"):
        CoolingCoilSubsystem().simulate(100.0, SetPointSchedule(values=(20.0, 21.0)))


def test_inlet_conditions_can_follow_a_schedule():
    """T_ai, RH_ai and T_cws may be functions of time: a warmer afternoon raises the coil's duty."""
    warm = InletConditions(t_ai_degc=lambda t: 28.0 + 4.0 * (t > 12 * 3600.0), rh_ai_pct=lambda t: 0 * t + 45.0)
    sub = CoolingCoilSubsystem("D1", inlet=warm)
    rec = sub.simulate(DAY, SetPointSchedule.constant(16.0), seed=1)
    t_ai = rec["t_ai_degc"]
    assert t_ai[0] == 28.0 and t_ai[-1] == 32.0
    early = (rec["t_s"] > 6 * 3600) & (rec["t_s"] < 12 * 3600)
    late = rec["t_s"] > 18 * 3600
    assert rec["q_coil_w"][late].mean() > rec["q_coil_w"][early].mean() * 1.1
    np.testing.assert_allclose(rec["t_ao_degc"][late].mean(), 16.0, atol=0.05)
