"""Linear sliding-mode observer for state-space plants (paper §2.1.2, Eq. 6-8, 14).

For a plant whose outputs measure the whole state (C square and invertible), the observer
xhat' = A xhat + B u - G_l e_y + G_n nu with the unit-vector term nu of Eq. 14 reaches e_y = 0 in finite
time when rho exceeds the fault size; the low-passed injection nu_eq then reconstructs

- an actuator fault:  nu_eq -> G_n^-1 ... = D f_i, so f_i = (D^T D)^-1 D^T nu_eq (Eq. 12, 15);
- a sensor fault:     on e_y = 0, d/dt f_o = A_y f_o + C G_n nu_eq with A_y = C A C^-1, so f_o is the
  output of that stable filter driven by nu_eq (A Hurwitz).
"""

from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array, positive
from ..blocks.filters import low_pass
from ..kernels.linear_smo import run_linear_smo
from ..results import FaultTrace, TimeSeriesResult

__all__ = ["LinearSMO", "LinearSMOResult"]


@dataclass(frozen=True)
class LinearSMOResult(TimeSeriesResult):
    """Time series of a linear SMO run: fault, its reconstruction, output error (rows per step).

    ``fault`` and ``f_hat`` are (N, q), ``e_y`` is (N, n); in a table they are the columns ``fault_j``,
    ``f_hat_j`` and ``e_y_j``.  :meth:`metrics` gives the error metrics of the reconstruction: one
    :func:`~incipient.results.error_metrics` dict for a single fault, else a dict ``{"fault_j": ...}``.
    """

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray
    e_y: np.ndarray
    settings: dict = field(default_factory=dict)

    COLUMNS = ("t_s",)

    def _columns(self):
        cols = {"t_s": self.t_s}
        for j in range(self.fault.shape[1]):
            cols[f"fault_{j}"] = self.fault[:, j]
            cols[f"f_hat_{j}"] = self.f_hat[:, j]
        for j in range(self.e_y.shape[1]):
            cols[f"e_y_{j}"] = self.e_y[:, j]
        return cols

    @classmethod
    def _from_table(cls, df, meta):
        def stack(prefix):
            names = sorted((c for c in df.columns if c.startswith(prefix) and c[len(prefix):].isdigit()),
                           key=lambda c: int(c[len(prefix):]))
            return np.column_stack([df[c].to_numpy(dtype=float) for c in names])

        return cls(df["t_s"].to_numpy(), stack("fault_"), stack("f_hat_"), stack("e_y_"),
                   settings=meta.get("settings", {}))

    def metrics(self, start_s=None):
        per = {f"fault_{j}": FaultTrace(self.t_s, self.fault[:, j], self.f_hat[:, j]).metrics(start_s)
               for j in range(self.fault.shape[1])}
        return per["fault_0"] if len(per) == 1 else per

    def reconstruction_error(self, start_s=0.0):
        """Largest |f - f_hat| over t >= start_s."""
        sel = self.t_s >= start_s
        return float(np.max(np.abs(self.fault[sel] - self.f_hat[sel])))


def _matrix(name, value, rows=None, cols=None):
    arr = np.atleast_2d(finite_array(name, np.atleast_2d(np.asarray(value, dtype=float)), ndim=2))
    if rows is not None and arr.shape[0] != rows:
        raise ValueError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if cols is not None and arr.shape[1] != cols:
        raise ValueError(f"{name} must have {cols} columns, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True, eq=False)
class LinearSMO:
    """Sliding-mode observer of Eq. 8 for x' = A x + B u + D f_i, y = C x + f_o (Eq. 6).

    Parameters
    ----------
    A, B, C, D : array_like
        Plant matrices; C must be square and invertible (outputs span the state).
    G_l : array_like
        Linear gain (Eq. 8); A - G_l C must be Hurwitz.  Default makes A - G_l C = -2 I.
    P : array_like
        Symmetric positive definite matrix of Eq. 14 (default I).
    rho : float
        Switching magnitude, must exceed the largest fault size (Eq. 14).
    tau_eq_s : float
        Time constant of the first-order filter recovering nu_eq from nu (Eq. 15, q = 1).
    dt_s : float
        Integration step, s; plant and observer are discretised exactly for inputs held over a step.
    fault_kind : {'actuator', 'sensor'}
        Which fault the injection reconstructs.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    G_l: np.ndarray | None = None
    P: np.ndarray | None = None
    rho: float = 1.0
    tau_eq_s: float = 0.05
    dt_s: float = 1e-4
    fault_kind: str = "actuator"

    def _matrices(self):
        A = _matrix("A", self.A)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {A.shape}")
        B = _matrix("B", self.B, rows=n)
        C = _matrix("C", self.C, cols=n)
        if C.shape[0] != n or abs(np.linalg.det(C)) < 1e-12:
            raise ValueError(f"C must be square and invertible (outputs span the state), got shape {C.shape}")
        D = _matrix("D", self.D, rows=n)
        G_l = A @ np.linalg.inv(C) + 2.0 * np.linalg.inv(C) if self.G_l is None else _matrix("G_l", self.G_l, n, n)
        P = np.eye(n) if self.P is None else _matrix("P", self.P, n, n)
        if not np.allclose(P, P.T) or np.min(np.linalg.eigvalsh(P)) <= 0:
            raise ValueError("P must be symmetric positive definite")
        if np.max(np.linalg.eigvals(A - G_l @ C).real) >= 0:
            raise ValueError("A - G_l C must be Hurwitz (choose G_l)")
        if self.fault_kind not in ("actuator", "sensor"):
            raise ValueError(f"fault_kind must be 'actuator' or 'sensor', got {self.fault_kind!r}")
        if self.fault_kind == "sensor" and np.max(np.linalg.eigvals(A).real) >= 0:
            raise ValueError("sensor-fault reconstruction needs a Hurwitz A")
        return A, B, C, D, G_l, P

    def simulate(self, t_end_s, u, f_i=None, f_o=None):
        """Run plant and observer from x = xhat = 0.

        ``u``, ``f_i``, ``f_o`` are functions of time (s) returning arrays of shape (N, m), (N, q), (N, p).
        Returns a :class:`LinearSMOResult` whose ``fault`` is f_i (actuator) or f_o (sensor).
        """
        A, B, C, D, G_l, P = self._matrices()
        dt = positive("dt_s", self.dt_s)
        rho = positive("rho", self.rho)
        n, m, q = A.shape[0], B.shape[1], D.shape[1]
        t = np.arange(int(round(positive("t_end_s", t_end_s) / dt))) * dt
        U = _matrix("u", np.asarray(u(t), dtype=float).reshape(t.size, m))
        Fi = np.zeros((t.size, q)) if f_i is None else _matrix("f_i", np.asarray(f_i(t)).reshape(t.size, q))
        Fo = np.zeros((t.size, n)) if f_o is None else _matrix("f_o", np.asarray(f_o(t)).reshape(t.size, n))
        G_n = np.eye(n)
        from scipy import signal

        plant = signal.cont2discrete((A, np.hstack([B, D]), C, np.zeros((n, m + q))), dt, "zoh")
        obs = signal.cont2discrete((A, np.hstack([B, -G_l, G_n]), C, np.zeros((n, m + 2 * n))), dt, "zoh")
        lpf = low_pass(self.tau_eq_s, 1).discretise(dt)
        gain = rho * (np.linalg.norm(D, 2) if self.fault_kind == "actuator" else 1.0)
        out_y, out_e, nu_eq = (np.empty((t.size, n)) for _ in range(3))
        run_linear_smo(
            np.ascontiguousarray(plant[0]), np.ascontiguousarray(plant[1]), C,
            np.ascontiguousarray(obs[0]), np.ascontiguousarray(obs[1]), P, gain, lpf.b, lpf.a,
            np.zeros((n, lpf.order)), np.zeros(n), np.zeros(n), np.zeros(m + q), U, Fi, Fo, out_y, out_e, nu_eq,
        )
        if self.fault_kind == "actuator":
            f_hat = nu_eq @ np.linalg.pinv(D).T  # (D^T D)^-1 D^T nu_eq, Eq. 15
            fault = Fi
        else:
            A_y = C @ A @ np.linalg.inv(C)
            recon = signal.cont2discrete((A_y, C @ G_n, np.eye(n), np.zeros((n, n))), dt, "zoh")
            f_hat = np.empty_like(nu_eq)
            z = np.zeros(n)
            for k in range(t.size):  # small post-processing filter, not part of the loop kernel
                f_hat[k] = z
                z = recon[0] @ z + recon[1] @ nu_eq[k]
            fault = Fo
        return LinearSMOResult(
            t_s=t, fault=fault, f_hat=f_hat, e_y=out_e,
            settings={"rho": rho, "tau_eq_s": self.tau_eq_s, "dt_s": dt, "fault_kind": self.fault_kind},
        )
