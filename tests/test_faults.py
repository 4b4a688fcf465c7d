import numpy as np
import pytest

from incipient.faults import (
    Intermittent, Ramp, RampHold, Step, actuator_fault, component_fault, sensor_fault,
)

T = np.array([0.0, 50.0, 100.0, 150.0, 200.0, 400.0])


def test_ramp():
    np.testing.assert_allclose(Ramp(1e-3, start_s=100.0).value(T), [0, 0, 0, 0.05, 0.1, 0.3])


def test_step():
    np.testing.assert_allclose(Step(0.2, start_s=100.0).value(T), [0, 0, 0.2, 0.2, 0.2, 0.2])


def test_ramp_then_hold():
    np.testing.assert_allclose(RampHold(1e-3, 50.0, 150.0).value(T), [0, 0, 0.05, 0.1, 0.1, 0.1])


def test_intermittent():
    f = Intermittent(0.5, period_s=100.0, duty=0.5, start_s=0.0)
    np.testing.assert_allclose(f.value([0.0, 25.0, 49.0, 50.0, 99.0, 100.0, 120.0]), [0.5, 0.5, 0.5, 0, 0, 0.5, 0.5])


def test_sum_of_shapes():
    f = Step(0.1, 100.0) + Ramp(1e-3, 0.0)
    np.testing.assert_allclose(f.value(T), [0.0, 0.05, 0.2, 0.25, 0.3, 0.5])


def test_locations_apply_where_they_act():
    t = np.array([0.0, 10.0])
    a = actuator_fault(Step(0.1))
    np.testing.assert_allclose(a.apply_to_input("u", t, [0.3, 0.3]), [0.4, 0.4])
    np.testing.assert_allclose(a.apply_to_output(t, [1.0, 1.0]), [1.0, 1.0])
    c = component_fault("m_air", Ramp(0.01), sign=-1.0)
    np.testing.assert_allclose(c.apply_to_input("m_air", t, [2.0, 2.0]), [2.0, 1.9])
    np.testing.assert_allclose(c.apply_to_input("u", t, [0.3, 0.3]), [0.3, 0.3])
    s = sensor_fault(Step(0.5, 5.0))
    np.testing.assert_allclose(s.apply_to_output(t, [1.0, 1.0]), [1.0, 1.5])


def test_bad_faults():
    with pytest.raises(ValueError, match="duty"):
        Intermittent(1.0, 10.0, duty=1.5)
    with pytest.raises(ValueError, match="period_s"):
        Intermittent(1.0, 0.0)
    with pytest.raises(ValueError, match="hold_s"):
        RampHold(1.0, 10.0, 5.0)
    with pytest.raises(ValueError, match="input_name"):
        component_fault("", Ramp(1.0))
    with pytest.raises(ValueError, match="rate_per_s"):
        Ramp(float("nan"))
