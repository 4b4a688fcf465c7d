import numpy as np
import pytest
from scipy import signal

from incipient import HammersteinModel, HammersteinPlant, Ramp, actuator_fault, sensor_fault


def test_eq28_coefficients_to_paper_digits():
    # Paper Eq. 28: G(z) = (0.003285 z + 0.003108) / (z^2 - 1.8401 z + 0.8465), ZOH at T = 10 s
    num, den = HammersteinModel.ideal(HammersteinPlant(), 10.0).coefficients()
    assert [round(x, 6) for x in num] == [0.003285, 0.003108]
    assert [round(x, 4) for x in den] == [1.0, -1.8401, 0.8465]


def test_static_gain_eq27():
    # q(u) = ln(30u + 1)/3.433 (Eq. 27); q(1) = ln 31 / 3.433 = 1.00028
    plant = HammersteinPlant()
    assert plant.static_gain(1.0) == pytest.approx(np.log(31.0) / 3.433, rel=1e-12)
    assert plant.static_gain(0.0) == 0.0


def test_plant_starts_in_steady_state_and_matches_lsim():
    plant = HammersteinPlant()
    u = np.where(np.arange(2000) < 500, 0.3, 0.6)
    r = plant.simulate(2000.0, u, dt_s=1.0)
    assert r.y[0] == pytest.approx(plant.steady_output(0.3), rel=1e-12)
    w = plant.static_gain(u)
    sys = signal.lti([1.0], [120.0**2, 240.0, 1.0])
    # independent check: scipy's ZOH lsim from the steady state at q(0.3)
    _, y_ref, _ = signal.lsim(sys, w - w[0], np.arange(2000.0), interp=False)
    np.testing.assert_allclose(r.y, y_ref + w[0], atol=1e-9)


def test_substeps_do_not_change_exact_zoh_response():
    plant = HammersteinPlant()
    fault = actuator_fault(Ramp(1e-5))
    a = plant.simulate(600.0, 0.3, dt_s=1.0, fault=fault)
    b = plant.simulate(600.0, 0.3, dt_s=1.0, fault=fault, substeps=4)
    np.testing.assert_allclose(a.y, b.y, atol=1e-12)


def test_actuator_and_sensor_faults_reach_the_output():
    plant = HammersteinPlant()
    ra = plant.simulate(5000.0, 0.3, fault=actuator_fault(Ramp(1e-6)))
    rs = plant.simulate(5000.0, 0.3, fault=sensor_fault(Ramp(1e-6)))
    assert ra.y[-1] > ra.y[0]
    assert rs.y[-1] - rs.y[0] == pytest.approx(rs.fault[-1], rel=1e-9)
    np.testing.assert_allclose(ra.u_plant - ra.u, ra.fault)


def test_plant_bad_inputs():
    with pytest.raises(ValueError, match="tau_s"):
        HammersteinPlant(tau_s=-1.0)
    plant = HammersteinPlant()
    with pytest.raises(ValueError, match="dt_s"):
        plant.simulate(100.0, 0.3, dt_s=0.0)
    with pytest.raises(ValueError, match="u"):
        plant.simulate(100.0, 1.5)
    with pytest.raises(ValueError, match="duration_s"):
        plant.simulate(10.5, 0.3, dt_s=1.0)
