"""The changing half of a fault monitor: everything it carries from one update to the next, as a value."""

from dataclasses import dataclass, field, replace

import numpy as np

from .alarms import AlarmState

__all__ = ["MonitorState"]


@dataclass(frozen=True, eq=False)
class MonitorState:
    """A monitor's state between two updates (never mutated; every update returns a new one).

    Attributes
    ----------
    estimator : EstimatorState or None
        The sliding-mode estimator's model history, filter states and memory; ``None`` before the first
        sample (the estimator starts from rest at the first row it sees).
    learning : LearningState
        The schedule's phase (stage, samples into it, MI stages done), the held f̂, the MI data of the
        stage in progress and the model in use (the learned confidences after MI stages).
    t_next_s : float or None
        Time of the next expected sample (``None`` before the first).
    last_row : ndarray
        The last sample seen, [output, inputs...] (the left end of an interpolated gap).
    f_hat : float
        The last reported fault estimate.
    n_samples, n_filled, n_restarts, n_dropped, seq : int
        Samples estimated (bridged ones included), samples bridged by interpolation, restarts after long
        gaps, rows dropped for a missing value, and updates applied.
    settled_from_s : float or None
        Samples before this time are within the estimator's settling after its last start or restart
        (not valid); ``None`` before the first sample.
    n_valid : int
        Samples reported valid so far.
    alarm : AlarmState
        The alarm's phase: active or not, and the confirmation or clearing run in progress.
    cov_last : dict or None
        For a unit reading trend logs: per change-of-value column its last reading ``[t_s, value]`` (None
        after a missing one), held into the next file as one file would hold it.
    f_hat_valid : float or None
        f̂ at the last valid sample (the headline estimate; None before the first valid sample).  ``f_hat``
        is the reported f̂ at the last sample, which moves on a little where samples are not valid (the
        integration is held, the filters settle).
    bias_z : ndarray or None
        With a bias map (:mod:`incipient.trust.bias_map`): its features' filter state after the last sample
        (None before the first sample and after a restart: the filters start at the next row).
    bias_held : float
        The map's correction at the last sample where the estimator's gate was open (held where it is not).
    f_hat_model : float or None
        The estimator's own f̂ at the last sample, before the bias map (None: ``f_hat``, there being no map);
        a restart holds it.
    f_hat_valid_model : float or None
        The estimator's own f̂ at the last valid sample, before the bias map (None: ``f_hat_valid``).
    beyond_trained : dict
        Per model column, the valid samples so far that lay beyond the range the fit's fault-free data
        covered (by more than the monitor's ``TRAINED_MARGIN``): where the model extrapolated.
    """

    estimator: object
    learning: object
    t_next_s: float | None = None
    last_row: np.ndarray | None = None
    f_hat: float = 0.0
    n_samples: int = 0
    n_filled: int = 0
    n_restarts: int = 0
    n_dropped: int = 0
    seq: int = 0
    settled_from_s: float | None = None
    n_valid: int = 0
    alarm: AlarmState = AlarmState()
    cov_last: dict | None = None
    f_hat_valid: float | None = None
    bias_z: np.ndarray | None = None
    bias_held: float = 0.0
    f_hat_model: float | None = None
    f_hat_valid_model: float | None = None
    beyond_trained: dict = field(default_factory=dict)

    @property
    def stage(self):
        return self.learning.stage

    @property
    def model(self):
        return self.learning.model

    def replace(self, **changes):
        return replace(self, **changes)

    def summary(self, sample_time_s):
        """Plain-data view: f̂, stage, samples and time seen, last sample time, counters."""
        last = None if self.t_next_s is None else self.t_next_s - sample_time_s
        return {"f_hat": float(self.f_hat), "stage": self.learning.stage, "stage_samples_done": int(self.learning.pos),
                "mi_stages_done": int(self.learning.mi_done), "samples": int(self.n_samples),
                "time_seen_s": float(self.n_samples * sample_time_s), "last_t_s": last,
                "filled_samples": int(self.n_filled), "restarts": int(self.n_restarts),
                "dropped_rows": int(self.n_dropped), "updates": int(self.seq), "valid_samples": int(self.n_valid),
                "valid_fraction": float(self.n_valid / self.n_samples) if self.n_samples else None,
                "alarm_state": self.alarm.to_dict(),
                "f_hat_last_valid": None if self.f_hat_valid is None else float(self.f_hat_valid),
                "f_hat_last_valid_model": float(self.f_hat_valid if self.f_hat_valid_model is None
                                                else self.f_hat_valid_model) if self.f_hat_valid is not None else None,
                "beyond_trained": dict(self.beyond_trained)}
