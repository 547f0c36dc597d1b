"""Atmospheric turbulence: the Dryden vertical gust as a 2-state shaping filter, sampled exactly.

MIL-F-8785C (1980, Sec. 3.7) and MIL-HDBK-1797 give the one-sided power spectral density
of the vertical gust velocity w met at airspeed V in frozen turbulence of scale length L_w and
intensity sigma_w, and its spectral factor H_w (Phi_w = |H_w(j omega)|^2):

    Phi_w(omega) = sigma_w^2 (L_w / (pi V)) (1 + 3 (T omega)^2) / (1 + (T omega)^2)^2,   T = L_w / V
    H_w(s)       = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T s) / (1 + T s)^2

with int_0^inf Phi_w d omega = sigma_w^2. That is the milspec's one-sided convention. For white
noise of unit intensity, E[n(t) n(t + tau)] = delta(tau) (two-sided PSD 1, var y =
(1/2pi) int |G|^2 d omega over the whole axis), H_w alone would give sigma_w^2 / pi; the
filter with variance sigma_w^2 is G_w(s) = sqrt(pi) H_w(s), which this module realises:

    x_dot = A x + B n,   w = C x,   x (2,) in m/s
    A = (1/T) [[0, 1], [-1, -2]],   B = [0, sigma_w / sqrt(T)]^T,   C = [1, sqrt(3)]

The stationary covariance solves A P + P A^T + B B^T = 0: P = (sigma_w^2 / 4) I, so var w =
C P C^T = sigma_w^2, and C exp(A tau) P C^T = sigma_w^2 (1 - tau / (2T)) exp(-tau / T), the
Dryden vertical correlation function.

Sampling at dt is exact (Van Loan, IEEE Trans. Autom. Control 23(3), 1978):

    x_{k+1} = Phi x_k + L n_k,   n_k ~ N(0, I_2),   Phi = exp(A dt),
    L L^T = Qd = int_0^dt exp(A t) B B^T exp(A t)^T dt = P - Phi P Phi^T,

so the discrete process keeps the stationary covariance P and the variance sigma_w^2 at every dt.
Random numbers come from a caller's ``np.random.Generator``; nothing here imports gymnasium.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# Mooij & Gransden (2016): L_w = 1100 m at the t = 63 s flight condition
# (MIL-F-8785C's high-altitude value is 1750 ft = 533 m).
DEFAULT_LENGTH_SCALE_M = 1100.0
N_GUST_STATES = 2

# sigma_w in m/s. moderate (probability of exceedance 1e-3) and severe are the paper's.
# light (probability 1e-2, MIL-F-8785C's "light") is read from MIL-F-8785C Fig. 7 as tabulated
# in JSBSim (JSBSim-Team/jsbsim, src/models/atmosphere/FGWinds.cpp, POE_Table row 3; FGWinds.h:
# "3=light, 4=moderate, 6=severe"): 0.4 ft/s at 35,000 ft and 0 at 45,000 ft, linear at 11 km =
# 36,089 ft -> 0.356 ft/s = 0.109 m/s. At 11 km that table gives less than the paper for the
# other two as well (1e-3: 4.9 ft/s = 1.50 m/s; 1e-5: 15.9 ft/s = 4.85 m/s).
TURBULENCE_PRESETS: dict[str, float] = {
    "none": 0.0,
    "light": 0.109,
    "moderate": 1.73,
    "severe": 6.0,
}


def _checked_real(name: str, value: object, *, positive: bool) -> float:
    """``value`` as a float, or a ValueError naming ``name`` if it is not finite and > 0 (>= 0)."""
    bound = "positive" if positive else "non-negative"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a finite {bound} number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or (number <= 0.0 if positive else number < 0.0):
        raise ValueError(f"{name} must be a finite {bound} number, got {number!r}")
    return number


MAX_SIGMA_W_M_S = 30.0  # 5x the paper's severe 6 m/s: beyond it the linearised gust model means nothing


def sigma_w_for(turbulence: str | float) -> float:
    """sigma_w in m/s for a preset name of ``TURBULENCE_PRESETS`` or a non-negative number."""
    if isinstance(turbulence, str):
        if turbulence in TURBULENCE_PRESETS:
            return TURBULENCE_PRESETS[turbulence]
        raise ValueError(
            f"turbulence {turbulence!r} is not a preset; choose one of {list(TURBULENCE_PRESETS)} or give sigma_w in m/s"
        )
    if (
        isinstance(turbulence, bool)
        or not isinstance(turbulence, numbers.Real)
        or not math.isfinite(float(turbulence))
        or not 0.0 <= float(turbulence) <= MAX_SIGMA_W_M_S
    ):
        raise ValueError(
            f"turbulence {turbulence!r} is neither a preset {list(TURBULENCE_PRESETS)}"
            f" nor a sigma_w in [0, {MAX_SIGMA_W_M_S:g}] m/s"
        )
    return float(turbulence)


def _psd_factor(matrix: FloatArray) -> FloatArray:
    """F with F F^T = matrix, from eigh: unlike Cholesky it holds for singular or rounding-indefinite input."""
    symmetric = 0.5 * (matrix + matrix.T)
    eigenvalues, eigenvectors = np.linalg.eigh(symmetric)
    return eigenvectors * np.sqrt(np.clip(eigenvalues, 0.0, None))


@dataclass(frozen=True)
class DrydenVertical:
    """The continuous Dryden vertical gust filter G_w(s) = sqrt(pi) H_w(s) (see module docstring)."""

    sigma_w_m_s: float
    airspeed_m_s: float
    length_scale_m: float = DEFAULT_LENGTH_SCALE_M

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma_w_m_s", _checked_real("sigma_w_m_s", self.sigma_w_m_s, positive=False))
        object.__setattr__(self, "airspeed_m_s", _checked_real("airspeed_m_s", self.airspeed_m_s, positive=True))
        object.__setattr__(self, "length_scale_m", _checked_real("length_scale_m", self.length_scale_m, positive=True))

    @property
    def time_constant_s(self) -> float:
        """T = L_w / V: the time to fly one scale length."""
        return self.length_scale_m / self.airspeed_m_s

    @property
    def stationary_variance_m2_s2(self) -> float:
        """var w = C P C^T = sigma_w^2."""
        return self.sigma_w_m_s**2

    @property
    def stationary_covariance_m2_s2(self) -> FloatArray:
        """P (2, 2) = (sigma_w^2 / 4) I, the solution of A P + P A^T + B B^T = 0."""
        return np.eye(N_GUST_STATES) * self.sigma_w_m_s**2 / 4.0

    def continuous_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """A (2, 2) in 1/s, B (2, 1) in m/s^0.5 per unit-intensity noise, C (1, 2)."""
        T = self.time_constant_s
        A = np.array([[0.0, 1.0], [-1.0, -2.0]]) / T
        B = np.array([[0.0], [self.sigma_w_m_s / math.sqrt(T)]])
        C = np.array([[1.0, math.sqrt(3.0)]])
        return A, B, C

    def discretize(self, dt_s: float) -> DiscreteDryden:
        """The exact sampled process at step ``dt_s`` (Van Loan's method)."""
        dt_s = _checked_real("dt_s", dt_s, positive=True)
        A, B, C = self.continuous_matrices()
        n = N_GUST_STATES
        # Van Loan (1978): expm([[-A, BB^T], [0, A^T]] dt) = [[., F12], [0, F22]], Phi = F22^T, Qd = F22^T F12.
        van_loan = np.zeros((2 * n, 2 * n))
        van_loan[:n, :n] = -A
        van_loan[:n, n:] = B @ B.T
        van_loan[n:, n:] = A.T
        exponential = scipy.linalg.expm(van_loan * dt_s)
        transition = exponential[n:, n:].T
        process_covariance = transition @ exponential[:n, n:]
        return DiscreteDryden(
            transition=transition,
            noise_factor=_psd_factor(process_covariance),
            output=C[0],
            stationary_covariance=self.stationary_covariance_m2_s2,
            dt_s=dt_s,
        )


@dataclass(frozen=True, eq=False)
class DiscreteDryden:
    """x_{k+1} = Phi x_k + L n_k, n_k ~ N(0, I_2); w_k = c . x_k in m/s.

    ``transition`` Phi (2, 2), ``noise_factor`` L (2, 2) with L L^T = Qd, ``output`` c (2,),
    ``stationary_covariance`` P (2, 2) in (m/s)^2 with P = Phi P Phi^T + L L^T. States are
    (2,) or a batch (n, 2) of independent processes; arrays are copied and made read-only.
    Row i of a batch uses the same draws as the i-th of n successive single-state calls.
    """

    transition: FloatArray
    noise_factor: FloatArray
    output: FloatArray
    stationary_covariance: FloatArray
    dt_s: float

    def __post_init__(self) -> None:
        shapes = {
            "transition": (N_GUST_STATES, N_GUST_STATES),
            "noise_factor": (N_GUST_STATES, N_GUST_STATES),
            "output": (N_GUST_STATES,),
            "stationary_covariance": (N_GUST_STATES, N_GUST_STATES),
        }
        for name, shape in shapes.items():
            array = np.array(getattr(self, name), dtype=np.float64)
            if array.shape != shape:
                raise ValueError(f"{name} has shape {array.shape}, expected {shape}")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name} has non-finite entries: {array!r}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        object.__setattr__(self, "dt_s", _checked_real("dt_s", self.dt_s, positive=True))

    @property
    def stationary_variance_m2_s2(self) -> float:
        """var w = c P c^T."""
        return float(self.output @ self.stationary_covariance @ self.output)

    @property
    def stationary_factor(self) -> FloatArray:
        """F with F F^T = P (Cholesky, (2, 2)): a stationary state is F z for z ~ N(0, I); zero
        for a silenced filter."""
        if not self.stationary_covariance.any():
            return np.zeros((N_GUST_STATES, N_GUST_STATES))
        return np.asarray(np.linalg.cholesky(self.stationary_covariance + 1e-30 * np.eye(N_GUST_STATES)), dtype=np.float64)

    def initial_state(self, rng: np.random.Generator, n: int | None = None) -> FloatArray:
        """A draw from the stationary distribution N(0, P): shape (2,), or (n, 2) for ``n`` processes."""
        _check_generator(rng)
        factor = self.stationary_factor
        if n is None:
            return factor @ rng.standard_normal(N_GUST_STATES)
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"n must be a positive integer or None, got {n!r}")
        return rng.standard_normal((int(n), N_GUST_STATES)) @ factor.T

    def step(self, state: FloatArray, rng: np.random.Generator) -> FloatArray:
        """The state one step ``dt_s`` later, same shape as ``state`` ((2,) or (n, 2))."""
        x = _checked_state(state)
        _check_generator(rng)
        return self.propagate(x, rng.standard_normal(x.shape))

    def propagate(self, state: FloatArray, normals: FloatArray) -> FloatArray:
        """x_{k+1} = Phi x_k + L n_k for given standard normals n_k (the shape of ``state``): the
        step of the envs, whose normals come from their own streams (``noise.py``)."""
        return state @ self.transition.T + normals @ self.noise_factor.T

    def silenced(self) -> DiscreteDryden:
        """The same filter with no noise and no output: sigma_w = 0 exactly (a filter built for
        sigma_w = 0 would divide by it)."""
        zero = np.zeros((N_GUST_STATES, N_GUST_STATES))
        return DiscreteDryden(self.transition, zero, np.zeros(N_GUST_STATES), zero, self.dt_s)

    def gust_m_s(self, state: FloatArray) -> float | FloatArray:
        """Vertical gust velocity w = c . x: a float for a (2,) state, (n,) for (n, 2)."""
        x = _checked_state(state)
        w = x @ self.output
        return float(w) if x.ndim == 1 else w


def _check_generator(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (e.g. the env's np_random), got {type(rng).__name__}")


def _checked_state(state: FloatArray) -> FloatArray:
    x = np.asarray(state, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[-1] != N_GUST_STATES:
        raise ValueError(f"state must have shape ({N_GUST_STATES},) or (n, {N_GUST_STATES}), got {x.shape}")
    return x
