"""The cooling coil's model and estimator (paper §3.2, §4.3): the coil FRM (Eq. 25), the model inputs from a
coil record, the training recipe of the off-line model, the FRSMO settings of §4.3 and the fouling record.

Choices (open points of the paper, each a parameter below, measured where a number is given):

- The FRM (Eq. 25) has four antecedents, U(n-1), ṁ_a(n-1), T_ao(n-1), T_ao(n-2); the paper's "five
  inputs" count the desired air flow ṁ_aD and the fault f_ṁa separately, which enter as one antecedent,
  ṁ_a = ṁ_aD - f_ṁa.  The air flow is expressed as a fraction of the coil's nominal flow, so f̂ is the
  flow reduction in the units of Fig. 14-15 (fraction of design air flow).
- Partitions (:data:`U_BREAKPOINTS`, :data:`AIR_FLOW_UNIVERSE`, :data:`T_AO_UNIVERSE_DEGC`): the valve
  signal U on 0-1 with sets denser near closed, where T_ao moves most; T_ao on 12-30 degC with five equally
  spaced sets (§3.2); the air flow on 0.55-1.05 of nominal with three sets.  With the nominal flow on the
  universe's edge (0.5-1.0, training to 1.0) the fault estimate's RMSE over a year was 0.043 instead of
  0.016.
- Training data (:func:`training_record`): :data:`TRAIN_DAYS` = 28 days of D1 without fault under the
  set-point disturbance (12-30 degC, 15-60 min steps) *and* a varying air flow (:data:`TRAIN_AIR_FLOW`: a
  VAV fan, 0.6-1.05 of nominal in 1-6 h steps; seed :data:`TRAIN_SEED`): with a constant air flow the
  air-flow antecedent is never excited and the model cannot know what a flow reduction does.
- FE (:func:`coil_estimator`): single-rate at the 10 s sample time (trend-log data have nothing finer),
  S = 5 de/dt + e, relay on/off at +/-0.001 with outputs +/-0.5 (§4.3, :mod:`incipient.paper`), AaF
  1/(1800 s + 1) and FEF 1/(4 h s + 1)^2 (below).  The relay's +/-0.5 is read on the model's normalised
  air-flow input (the paper normalises every input to [0, 1]), i.e. :data:`INJECTION_GAIN` G_n = 0.5 of
  nominal flow per unit: +/-0.25 of design flow, enough for the 24 % fault.  With G_n = 1 (+/-0.5 of design
  flow) the limit cycle is larger and the estimate of a zero fault is biased by -0.016 instead of -0.001
  (10 days of D1).
- AaF (:data:`AAF_TAU_S`): §4.3 gives no filters for the coil; Table 1's 1/(200 s + 1) lets the relay's
  limit cycle through the concave T_ao(ṁ_a) bias the estimate: constant faults of 0.1 / 0.2 were
  estimated at 0.082 / 0.171.  A slower AaF, 1/(1800 s + 1), gives 0.096 / 0.191 (600 s: 0.092 / 0.185;
  3600 s: 0.097 / 0.192) and its lag is nothing beside a fault that grows over months.
- FEF (:data:`FEF_TAU_S`): for the same reason 1/(4 h s + 1)^2 instead of Table 1's 1/(3600 s + 1)^2:
  over a year of D1 the RMSE fell from 0.0045 to 0.0031 (12 h: 0.0029) while its lag (8 h) costs 1e-4 at
  12 % per year.
- The actuator fault (:data:`ACTUATOR_INJECTION_GAIN`) enters through the U antecedent (D = +1): the
  relay's +/-0.5 gives +/-0.125 of travel (1.25 V), and the gain is negative because a positive injection
  on U opens the valve and cools the air (G_n must make a positive injection raise the model output).
"""

import numpy as np

from ..blocks.filters import low_pass
from ..faults import Ramp
from ..models.fuzzy_relational import FuzzyRelationalModel
from ..models.fuzzy_sets import FuzzyVariable
from ..observers.sliding_mode import HysteresisRelay, SlidingModeFaultEstimator
from ..paper import AAF_ORDER, FEF_ORDER, FOULING_REDUCTION_PER_YEAR, SEC43_C1, SEC43_C2, SEC43_RELAY
from ..plants.coil import AirFlowSchedule, CoilFaults, CoolingCoilSubsystem, FoulingFault
from ..units import DAY_S, HOUR_S, YEAR_S

__all__ = ["coil_frm", "model_inputs", "training_record", "train_coil_model", "coil_estimator",
           "actuator_estimator", "fouling_record", "U_BREAKPOINTS", "AIR_FLOW_UNIVERSE", "T_AO_UNIVERSE_DEGC",
           "TRAIN_AIR_FLOW", "TRAIN_DAYS", "TRAIN_SEED", "SAMPLE_TIME_S", "INJECTION_GAIN", "AAF_TAU_S",
           "FEF_TAU_S", "ACTUATOR_INJECTION_GAIN", "FOULING_SEED"]

#: valve signal partition, denser near closed where T_ao moves most (fraction of the 0-10 V signal)
U_BREAKPOINTS = (0.0, 0.05, 0.12, 0.25, 0.45, 0.7, 1.0)
#: fraction of nominal air flow, three sets (1.0 must not sit on the edge)
AIR_FLOW_UNIVERSE = (0.55, 1.05)
#: §3.2: five equally spaced sets
T_AO_UNIVERSE_DEGC = (12.0, 30.0)
#: the training record's air flow, fraction of nominal (random 1-6 h steps)
TRAIN_AIR_FLOW = (0.6, 1.05)
TRAIN_DAYS = 28
TRAIN_SEED = 11
#: the FRM's sample time, s (the simulator's record step)
SAMPLE_TIME_S = 10.0
#: G_n: relay output -> normalised air flow (fraction of nominal per unit)
INJECTION_GAIN = 0.5
#: AaF 1/(1800 s + 1) (module docstring)
AAF_TAU_S = 1800.0
#: FEF 1/(4 h s + 1)^2 (module docstring)
FEF_TAU_S = 4 * HOUR_S
#: G_n for the actuator fault through U: +/-0.5 relay -> +/-0.125 of travel (1.25 V); a positive injection cools
ACTUATOR_INJECTION_GAIN = -0.25
#: seed of the test records (fouling, actuator drift) the studies estimate on
FOULING_SEED = 5


def coil_frm():
    """Eq. 25: T_ao(n) = R o U(n-1) o ṁ_a(n-1) o T_ao(n-1) o T_ao(n-2) (7 x 3 x 5 x 5 = 525 rules, two
    output sets)."""
    return FuzzyRelationalModel(
        output="t_ao", antecedents=(("u", 1), ("m_air", 1), ("t_ao", 1), ("t_ao", 2)),
        variables={"u": FuzzyVariable(0.0, 1.0, U_BREAKPOINTS),
                   "m_air": FuzzyVariable.uniform(*AIR_FLOW_UNIVERSE, 3),
                   "t_ao": FuzzyVariable.uniform(*T_AO_UNIVERSE_DEGC, 5)},
        sample_time_s=SAMPLE_TIME_S,
    )


def model_inputs(record, design):
    """(y, exog, truth) for the FRM/estimator from a coil record: y = measured T_ao, exog = [u (0-1),
    desired air flow as a fraction of nominal], truth = the flow reduction as a fraction of nominal."""
    df = record.to_dataframe() if hasattr(record, "to_dataframe") else record
    m_nom = design.coil.m_air_nom_kg_s
    desired = df["m_air_desired_kg_s"].to_numpy() / m_nom
    exog = np.column_stack([df["u_v"].to_numpy() / 10.0, desired])
    truth = desired - df["m_air_kg_s"].to_numpy() / m_nom
    return df["t_ao_degc"].to_numpy(), exog, truth


def training_record(design="D1", days=TRAIN_DAYS, seed=TRAIN_SEED):
    """Fault-free record for off-line training: set-point and air-flow excitation (module docstring).
    Returns (subsystem, record)."""
    sub = CoolingCoilSubsystem(design)
    return sub, sub.simulate(days * DAY_S, air_flow=AirFlowSchedule(*TRAIN_AIR_FLOW), seed=seed)


def train_coil_model(design="D1", days=TRAIN_DAYS, seed=TRAIN_SEED):
    """The off-line model: :func:`coil_frm` fitted (batch least squares) on :func:`training_record`."""
    sub, rec = training_record(design, days, seed)
    y, exog, _ = model_inputs(rec, sub.design)
    return coil_frm().fit({"u": exog[:, 0], "m_air": exog[:, 1], "t_ao": y})


def coil_estimator(model, fault_channel="m_air", fault_gain=-1.0, **kw):
    """FRSMO with the §4.3 settings (surface and relay, :mod:`incipient.paper`) and the coil's filters and
    injection gain (module docstring); the fault reduces the ``fault_channel`` input (D = -1).  Keywords
    override any setting."""
    settings = dict(c1=SEC43_C1, c2=SEC43_C2, switching=HysteresisRelay(*SEC43_RELAY), mode="single-rate",
                    fault_channel=fault_channel, fault_gain=fault_gain, aaf=low_pass(AAF_TAU_S, AAF_ORDER),
                    fef=low_pass(FEF_TAU_S, FEF_ORDER), injection_gain=INJECTION_GAIN)
    settings.update(kw)
    return SlidingModeFaultEstimator(model, **settings)


def actuator_estimator(model, **kw):
    """:func:`coil_estimator` for the valve-actuator offset: the fault enters the U input (D = +1) with
    G_n = :data:`ACTUATOR_INJECTION_GAIN`."""
    return coil_estimator(model, **{"fault_channel": "u", "fault_gain": 1.0,
                                    "injection_gain": ACTUATOR_INJECTION_GAIN, **kw})


def fouling_record(design, days, reduction_per_year=FOULING_REDUCTION_PER_YEAR, seed=FOULING_SEED, progress=None):
    """The fouling test record: constant nominal air flow, flow reduction ramping at ``reduction_per_year``
    (default the paper's 12 % per year).  ``progress(seconds_done)`` is passed to the simulator.  Returns
    (subsystem, record)."""
    sub = CoolingCoilSubsystem(design)
    faults = CoilFaults(fouling=FoulingFault(Ramp(reduction_per_year / YEAR_S)))
    return sub, sub.simulate(days * DAY_S, faults=faults, seed=seed, progress=progress)
