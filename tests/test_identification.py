import numpy as np
import pytest

from incipient.blocks.excitation import random_steps
from incipient.experiments.identification import (excitation_record, frm_hammerstein, two_tank_frm)
from incipient.plants import TwoTankPlant


def test_random_steps_hold_and_levels():
    u = random_steps(5000, hold_samples=(6, 60), levels=(0.2, 0.8), seed=3)
    assert u.shape == (5000,) and 0.2 <= u.min() and u.max() <= 0.8
    runs = np.diff(np.flatnonzero(np.diff(u) != 0))
    assert runs.min() >= 6 and runs.max() < 60
    np.testing.assert_array_equal(u, random_steps(5000, hold_samples=(6, 60), levels=(0.2, 0.8), seed=3))


@pytest.mark.parametrize("kw, match", [({"hold_samples": (0, 5)}, "hold_samples"),
                                       ({"levels": (1.0, 0.0)}, "levels"), ({"n_samples": 0}, "n_samples")])
def test_random_steps_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        random_steps(**{"n_samples": 10, **kw})


def test_two_tank_steady_state_and_bad_input():
    p = TwoTankPlant()
    r = p.simulate(40_000.0, 0.6, dt_s=10.0)
    np.testing.assert_allclose(r.y, p.steady_levels(0.6)[1], rtol=1e-9)  # starts and stays at steady state
    r = p.simulate(40_000.0, np.r_[np.full(10, 0.2), np.full(3990, 0.6)], dt_s=10.0)
    np.testing.assert_allclose(r.y[-1], 0.36, rtol=1e-3)
    with pytest.raises(ValueError, match="row 3"):
        p.simulate(100.0, [0.1, 0.2, 0.3, 1.2, 0.5, 0.1, 0.1, 0.1, 0.1, 0.1], dt_s=10.0)
    with pytest.raises(ValueError, match="k\\[1\\]"):
        TwoTankPlant(k=(0.005, -1.0))


def test_second_plant_identified_by_the_same_code():
    """Two cascaded tanks: measured free-run RMSE 1.24 % of the output range on held-out data."""
    plant = TwoTankPlant()
    model = two_tank_frm().fit(excitation_record(plant, 100_000, seed=1))
    test = excitation_record(plant, 20_000, seed=2)
    assert model.score(test, "free-run") / np.ptp(test["y"]) < 0.02
    assert model.n_confidences_clipped_ == 0


def test_frm_hammerstein_smoke_compares_with_ideal_model():
    r = frm_hammerstein(smoke=True)
    m = r.metrics
    assert m["identification"]["free_run_rmse_percent_of_range"] < 1.0
    # the identified model's estimate stays close to the ideal model's (measured 0.3e-3 at full length)
    assert m["rms_difference_frm_vs_ideal"] < 0.25 * m["final_f_hat"]["true"]
    assert 0.0 < m["final_f_hat"]["frm"] < m["final_f_hat"]["true"]
    assert set(r.series.columns) == {"t_s", "fault", "f_hat_ideal", "f_hat_frm"}
