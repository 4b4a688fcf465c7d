"""The paper's numbers, written once (Zhou, Liu & Dexter, *Estimation of an incipient fault using an
adaptive neurofuzzy sliding-mode observer*), each with the equation, table or section it comes from.

Constants only (layer 0: imports nothing).  Every default of the package that is the paper's value reads it
from here: the estimator's defaults (``observers.sliding_mode``), the configuration-file defaults
(``io.config``), the Hammerstein base case (``experiments.hammerstein``), the coil preset
(``presets.coil``).  The last section holds the few defaults that are *not* in the paper (open choices,
documented here) so that they too have one home.
"""

__all__ = [
    "TABLE1_C1", "TABLE1_C2", "TABLE1_SURFACE", "TABLE1_SWITCHING_GAIN", "TABLE1_AAF_TAU_S", "TABLE1_FEF_TAU_S",
    "TABLE1_FAULT_RATE_PER_S", "TABLE1_CONTROL_SIGNAL", "AAF_ORDER", "FEF_ORDER", "SEC41_DURATION_S",
    "TABLE2_AAF_TAUS_S", "TABLE3_FEF_TAUS_S", "FIG13_RATES_PER_S", "FIG13_DELTA_F", "TABLE4_SENSITIVE",
    "SEC43_C1", "SEC43_C2", "SEC43_SURFACE", "SEC43_RELAY", "FOULING_REDUCTION_PER_YEAR", "FIG14_DAYS",
    "FIG15_DAYS", "FIG14_OFFSETS", "TABLE6_RMSE", "RF_TAU_S", "FINE_STEP_S",
]

# ------------------------------------------------------------------------------------ §4.1, Table 1
#: Sliding surface S = c1 de/dt + c2 e (Eq. 29) of Table 1: S = 500 de/dt + e.
TABLE1_C1 = 500.0
TABLE1_C2 = 1.0
TABLE1_SURFACE = (TABLE1_C1, TABLE1_C2)
#: Switching gain M of nu = M sign(S) (§4.1, Table 1).
TABLE1_SWITCHING_GAIN = 0.5
#: Anti-aliasing filter 1/(200 s + 1) (Eq. 16, Table 1).
TABLE1_AAF_TAU_S = 200.0
#: Fault estimation filter 1/(3600 s + 1)^2 (Eq. 15, Table 1).
TABLE1_FEF_TAU_S = 3600.0
#: Orders of the AaF (first order, Eq. 16) and of the FEF (second order, Eq. 15) in Table 1.
AAF_ORDER = 1
FEF_ORDER = 2
#: Incipient actuator fault of Table 1: a ramp of 1e-6 per second.
TABLE1_FAULT_RATE_PER_S = 1e-6
#: Constant control signal u_a of Table 1.
TABLE1_CONTROL_SIGNAL = 0.3
#: §4.1: "the simulation time is 10,000 s".
SEC41_DURATION_S = 10_000.0

# ------------------------------------------------------------------------------------ §4.1, Tables 2-4, Fig. 13
#: Table 2: the four anti-aliasing filters 1/(tau s + 1).
TABLE2_AAF_TAUS_S = {"AaF1": 400.0, "AaF2": 300.0, "AaF3": 200.0, "AaF4": 100.0}
#: Table 3: the four fault estimation filters 1/(tau s + 1)^2.
TABLE3_FEF_TAUS_S = {"FEF1": 1200.0, "FEF2": 2400.0, "FEF3": 3600.0, "FEF4": 6000.0}
#: Fig. 13: the two fault rates, per second.
FIG13_RATES_PER_S = {"f1": 1e-6, "f2": 0.2e-6}
#: Fig. 13: the paper's Δf for the two rates.
FIG13_DELTA_F = {"f1": 5.8589e-4, "f2": 5.8872e-5}
#: Table 4: which factors the paper finds the estimate sensitive to.
TABLE4_SENSITIVE = {"parameter_settings": False, "fault_rate": False, "control_signal": True, "aaf": True,
                    "fef": True}

# ------------------------------------------------------------------------------------ §4.3, the cooling coil
#: Sliding surface of the coil's FRSMO: S = 5 de/dt + e (§4.3).
SEC43_C1 = 5.0
SEC43_C2 = 1.0
SEC43_SURFACE = (SEC43_C1, SEC43_C2)
#: Hysteresis relay of §4.3: (switch on at S >, switch off at S <, high output, low output).
SEC43_RELAY = (0.001, -0.001, 0.5, -0.5)
#: Air-side fouling: the air flow falls by 12 % of its design value per year (-12 % after one year, Fig. 14;
#: -24 % after two, Fig. 15 / Table 6).
FOULING_REDUCTION_PER_YEAR = 0.12
#: Fig. 14 covers one year of fouling; Fig. 15 and Table 6 two years.
FIG14_DAYS = 365
FIG15_DAYS = 730
#: Fig. 14: average offsets of f̂ for Model A (trained and run on the same design) and Model B.
FIG14_OFFSETS = {"offset_model_a": 0.03, "offset_model_b": 0.11}
#: Table 6: RMSE of f̂ over two years for the three schedules of Table 5.
TABLE6_RMSE = {"rmse_once_only": 0.0018, "rmse_weekly": 0.0013, "rmse_two_week": 0.0010}

# ------------------------------------------------------------------------------------ not in the paper
# Open choices, documented here: the paper leaves them unspecified; these are the package's defaults.
#: Reconstruction filter on the held model output: a zero-order hold followed by 1/(10 s + 1).
RF_TAU_S = 10.0
#: Fine step of plant measurement, surface and switching in the multi-rate loop.
FINE_STEP_S = 1.0
