"""Choosing the initial funnels for a start: which ``rho_0`` admits it, and a fitted preset.

At t0 the band of error i is, with ``s = sign(e_i(t0))`` (``docs/derivations.md``, eq. 3)::

    s = +1:  ((1 - delta_l) rho_0 - rho_inf,  (1 + delta_r) rho_0 - rho_inf)
    s = -1:  (-(1 + delta_l) rho_0 + rho_inf, -(1 - delta_r) rho_0 + rho_inf)

so ``e_i(t0)`` is inside it exactly when, with ``a = |e_i(t0)|``, the near side
``delta_n = delta_r`` (s = +1) or ``delta_l`` (s = -1) and the far side ``delta_f`` the other,

    (a + rho_inf) / (1 + delta_n) < rho_0 < (a + rho_inf) / (1 - delta_f)   and rho_0 > rho_inf

(no upper limit when ``delta_f = 1``). :func:`fit_initial_funnels` puts each initial error at
the centre of its band: ``rho_0 = (a + rho_inf) / (1 + (delta_n - delta_f) / 2)``, clipped into
that interval.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from numpy.typing import ArrayLike

from ._core import ControllerParams, PerformanceParams, tracking_errors

__all__ = ["admissible_rho_0", "fit_initial_funnels", "initial_errors"]


def admissible_rho_0(perf: PerformanceParams, e0: float) -> tuple[float, float]:
    """Open interval of ``rho_0`` whose band at t0 contains the initial error ``e0``.

    The upper end is ``inf`` when the far side's delta is 1. Raises ``ValueError`` when no
    ``rho_0`` works (only for ``e0 = 0`` with the far side's delta 0).
    """
    if not math.isfinite(e0):
        raise ValueError(f"e0 = {e0} must be finite")
    a = abs(float(e0))
    s = -1.0 if e0 < 0.0 else 1.0  # sign(0) = +1, as in the controller
    near, far = (perf.delta_r, perf.delta_l) if s > 0 else (perf.delta_l, perf.delta_r)
    lo = max((a + perf.rho_inf) / (1.0 + near), perf.rho_inf)
    hi = (a + perf.rho_inf) / (1.0 - far) if far < 1.0 else math.inf
    if not lo < hi:
        raise ValueError(
            f"no rho_0 admits e0 = {e0:g}: with rho_inf = {perf.rho_inf:g} and delta "
            f"(near, far) = ({near:g}, {far:g}) the band at t0 never contains it; raise the "
            "far side's delta above 0"
        )
    return lo, hi


def initial_errors(pose: ArrayLike, reference_position: ArrayLike) -> tuple[float, float]:
    """(e1, e2) of eq. (2) for ``pose = (x, y, phi)`` and the reference point ``p_d(t0)``."""
    p = np.asarray(pose, dtype=float)
    if p.shape != (3,):
        raise ValueError(f"pose must have shape (3,) = (x, y, phi), got shape {p.shape}")
    pd = np.asarray(reference_position, dtype=float)
    if pd.shape != (2,):
        raise ValueError(f"reference_position must have shape (2,), got shape {pd.shape}")
    te = tracking_errors(p, pd)
    return float(te.e1), float(te.e2)


def _fit(perf: PerformanceParams, e0: float) -> PerformanceParams:
    lo, hi = admissible_rho_0(perf, e0)
    a = abs(e0)
    near, far = (perf.delta_r, perf.delta_l) if e0 >= 0.0 else (perf.delta_l, perf.delta_r)
    rho_0 = (a + perf.rho_inf) / (1.0 + 0.5 * (near - far))
    if not lo < rho_0 < hi:
        rho_0 = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo + 1e-9
    if not rho_0 > perf.rho_inf:  # lo == rho_inf and a tiny interval: step inside it
        rho_0 = math.nextafter(perf.rho_inf, math.inf)
    out = copy.copy(perf)
    out.rho_0 = rho_0
    return out


def fit_initial_funnels(
    params: ControllerParams, pose: ArrayLike, reference_position: ArrayLike
) -> ControllerParams:
    """A copy of ``params`` whose ``perf_1.rho_0`` and ``perf_2.rho_0`` centre the initial
    errors of this start in their funnels (every other field unchanged).

    Use it when ``Controller.reset`` (or ``simulate``) refuses a start with "initial e1 ... is
    outside its funnel": ``params = fit_initial_funnels(params, pose, reference.sample(t0)[0])``.
    """
    e1, e2 = initial_errors(pose, reference_position)
    out = params.copy()
    out.perf_1 = _fit(params.perf_1, e1)
    out.perf_2 = _fit(params.perf_2, e2)
    return out
