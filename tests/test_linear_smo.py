import numpy as np
import pytest

from incipient import LinearSMO

# Second-order plant x1' = x2, x2' = -2 x1 - 3 x2 + u + f_i (poles -1, -2), both states measured.
A = [[0.0, 1.0], [-2.0, -3.0]]
B = [[0.0], [1.0]]
C = np.eye(2)
D = [[0.0], [1.0]]


def test_actuator_fault_reconstruction():
    smo = LinearSMO(A, B, C, D, rho=2.0, tau_eq_s=0.05, dt_s=1e-4)
    r = smo.simulate(20.0, lambda t: np.sin(t), f_i=lambda t: 0.5 * np.sin(0.5 * t))
    # sliding reached: output error at the chattering level
    assert np.max(np.abs(r.e_y[r.t_s > 2.0])) < 1e-3
    # reconstruction error after the reaching phase: lag of the nu_eq filter (tau * df/dt = 0.0125) plus
    # chattering; measured 0.0127 on 0.5 amplitude
    assert r.reconstruction_error(start_s=2.0) < 0.015


def test_sensor_fault_reconstruction():
    smo = LinearSMO(A, B, C, D, rho=2.0, tau_eq_s=0.05, dt_s=1e-4, fault_kind="sensor")
    ramp = lambda t: np.c_[0.02 * np.clip(t - 1.0, 0.0, 10.0), np.zeros_like(t)]  # noqa: E731
    r = smo.simulate(20.0, lambda t: np.sin(t), f_o=ramp)
    # measured 0.0011 on a fault of 0.2
    assert r.reconstruction_error(start_s=2.0) < 0.005


def test_rho_too_small_fails_to_reconstruct():
    smo = LinearSMO(A, B, C, D, rho=0.2, tau_eq_s=0.05, dt_s=1e-4)
    r = smo.simulate(10.0, lambda t: np.zeros_like(t), f_i=lambda t: np.full_like(t, 0.5))
    assert r.reconstruction_error(start_s=5.0) > 0.1


def test_bad_linear_smo():
    with pytest.raises(ValueError, match="C must be square"):
        LinearSMO(A, B, [[1.0, 0.0]], D).simulate(1.0, lambda t: np.zeros_like(t))
    with pytest.raises(ValueError, match="rho"):
        LinearSMO(A, B, C, D, rho=0.0).simulate(1.0, lambda t: np.zeros_like(t))
    with pytest.raises(ValueError, match="Hurwitz"):
        LinearSMO(A, B, C, D, G_l=np.zeros((2, 2)) - 5 * np.eye(2)).simulate(1.0, lambda t: np.zeros_like(t))
