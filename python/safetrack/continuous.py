"""The ``continuous`` time model: the closed loop as an ODE solved by a stiff solver.

The zero-order-hold model (:func:`safetrack.simulate`) samples the controller every ``dt`` and
holds the command. Here the controller is evaluated at every instant the solver asks for, so the
paper's continuous-time claims (eq. 12, Theorems 1-2) can be checked directly, and the ZOH runs
can be shown to converge to it as ``dt`` shrinks.

State (7): the error coordinates ``(xe, ye) = p_d(t) - p`` (not ``(x, y)``: they keep their
relative precision when e1 is microns), the heading ``phi`` and ``eta = (1r, 1l, 2r, 2l)`` of
eq. (7). Right-hand side, with ``(u, w)`` from :meth:`Controller.evaluate` at the current eta::

    xe' = xd' - u cos(phi),  ye' = yd' - u sin(phi),  phi' = w,
    eta_j' = c_j (tau_j - kappa eta_j)        (eq. 7; zero for the inflexible method)

The controller depends on positions only through differences, so it is evaluated in the frame
centred on ``p_d(t)`` (robot at ``-(xe, ye)``, reference at the origin, obstacles shifted by
``-p_d(t)``): ``e1 = hypot(xe, ye)`` is then exact instead of a difference of two ~100 m numbers.
Obstacles move at constant velocity (centre ``position + velocity t``).

A run stops at the first of (terminal events located on the solver's dense output):

- ``bound_violation``: an error at or beyond its flexible bound, event ``q_max - |q_i|`` with
  ``q_i = (2 e_i - ebar_ir + ebar_il) / (ebar_ir + ebar_il)`` unclipped (the controller's
  ``bound_violation`` status starts at ``|q| >= q_max``);
- ``e2_singular``: ``|e2| >= pi/2``, event ``cos(e2) = (xe cos(phi) + ye sin(phi)) / e1``;
- ``e1_zero``: e1 at or below ``params.e1_min`` (phi_d undefined), event ``e1 - e1_min``;
- ``nonfinite``: a non-finite state or a zero command from the controller at an accepted step;
- ``solver_failure``: the solver could not advance (if the last accepted state is within
  ``1e-6`` of one of the limits above, that limit is reported instead, as the solution runs into
  it: eq. (7)'s gains grow like ``1 / (distance to the bound)``, so the stiffness is unbounded
  there).

Solver: the default is ``Radau`` (implicit Runge-Kutta, order 5, L-stable). It needs the fewest
steps at tight tolerances and stays accurate through the CBF filter's switches (the right-hand
side is continuous but not differentiable where a constraint becomes active or tau starts or
caps; even so Radau needs only ~3e3 steps for the paper scenario's 300 s). ``BDF`` and
``LSODA`` are also accepted (any ``scipy.integrate.OdeSolver`` name is): they are faster but,
at the same tolerances, measurably less accurate (see ``tests/python/test_continuous.py``);
LSODA also does not reject non-finite trial values, which the eq. (7) singularity at a bound
produces.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.integrate
from scipy.integrate import OdeSolution
from scipy.optimize import brentq

from . import _core

__all__ = [
    "FAILURE_KINDS",
    "ContinuousResult",
    "simulate_continuous",
]

#: Values of :attr:`ContinuousResult.failure_kind` (besides None for a completed run).
FAILURE_KINDS: tuple[str, ...] = (
    "bound_violation",
    "e2_singular",
    "e1_zero",
    "nonfinite",
    "solver_failure",
)

# Status bit OR-ed into ``failure_status`` for each kind (solver_failure adds none).
_KIND_BIT: dict[str, int] = {
    "bound_violation": int(_core.status.bound_violation),
    "e2_singular": int(_core.status.e2_singular),
    "e1_zero": int(_core.status.e1_floor),
    "nonfinite": int(_core.status.numerical_failure),
}

# Event vector: (q_max - |q_1|, q_max - |q_2|, cos(e2), e1 - e1_min); kind and detail of each.
_EVENT_KIND: tuple[str, ...] = ("bound_violation", "bound_violation", "e2_singular", "e1_zero")
_EVENT_DETAIL: tuple[str, ...] = (
    "e1 reached its flexible bound",
    "e2 reached its flexible bound",
    "|e2| reached pi/2",
    "e1 reached e1_min",
)
# After a solver failure: a limit closer than this (in event units) is reported as the cause.
_NEAR_LIMIT = 1e-6

_ZERO_COMMAND = int(_core.status.zero_command)

# The step record of the C++ simulator (SimulationResult.schema()): its float columns; the
# *_measured ones equal the true signals here (no sensor in continuous time).
_STEP_COLUMNS: tuple[str, ...] = tuple(
    c["name"] for c in _core.SimulationResult.schema()
    if not c["per_obstacle"] and c["dtype"] == "float64"
)  # fmt: skip
_MEASURED_COLUMNS: tuple[str, ...] = tuple(c for c in _STEP_COLUMNS if c.endswith("_measured"))
_SCALAR_COLUMNS: tuple[str, ...] = tuple(c for c in _STEP_COLUMNS if c not in _MEASURED_COLUMNS)
_OBSTACLE_COLUMNS: tuple[str, ...] = tuple(
    c["name"] for c in _core.SimulationResult.schema()
    if c["per_obstacle"] and c["dtype"] == "float64"
)  # fmt: skip


@dataclass
class ContinuousResult:
    """Signals of :func:`simulate_continuous` on a uniform grid of ``sample_dt``.

    Same attribute names and meanings as the ZOH :class:`safetrack.SimulationResult`: row k is
    the state at ``t[k]`` with every controller signal re-evaluated there (from the solver's
    dense output). Per-obstacle arrays have shape ``(rows, n_obstacles)``. When the run stops
    early the last row is at ``failure_time``. ``steps`` counts accepted solver steps.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    phi_d: np.ndarray
    e1_upper: np.ndarray
    e1_lower: np.ndarray
    e2_upper: np.ndarray
    e2_lower: np.ndarray
    e1_upper_inflexible: np.ndarray
    e1_lower_inflexible: np.ndarray
    e2_upper_inflexible: np.ndarray
    e2_lower_inflexible: np.ndarray
    eta_1r: np.ndarray
    eta_1l: np.ndarray
    eta_2r: np.ndarray
    eta_2l: np.ndarray
    zeta_1: np.ndarray
    zeta_2: np.ndarray
    tau: np.ndarray
    u_star: np.ndarray
    w_star: np.ndarray
    w_opt: np.ndarray
    u: np.ndarray
    w: np.ndarray
    status: np.ndarray  #: uint32 status bits of the controller at each row
    h: np.ndarray
    distance: np.ndarray
    cbf_a: np.ndarray
    cbf_b: np.ndarray
    active: np.ndarray  #: bool (rows, n_obstacles)
    n_obstacles: int
    completed: bool
    #: controller status at the stopping point OR the bit of the failure kind (0 if completed)
    failure_status: int
    failure_time: float  #: [s] (0.0 when completed, as SimulationResult)
    final_pose: np.ndarray  #: (3,) pose at the end of the run
    reset_report: _core.ResetReport
    steps: int  #: accepted solver steps
    failure_kind: str | None  #: one of FAILURE_KINDS, or None when completed
    failure_detail: str | None  #: which limit was met, in words
    nfev: int  #: right-hand-side evaluations by the solver (incl. finite-difference Jacobians)
    njev: int  #: Jacobian evaluations
    nlu: int  #: LU decompositions
    wall_time: float  #: [s] integration + resampling
    solver: str  #: the scipy OdeSolver used
    rtol: float
    atol: float

    @property
    def rows(self) -> int:
        """Number of recorded rows."""
        return int(self.t.size)

    def __len__(self) -> int:
        return self.rows

    # No sensor model in continuous time: the controller sees the true pose.
    x_measured = property(lambda self: self.x, doc="= x (no sensor in continuous time)")
    y_measured = property(lambda self: self.y, doc="= y")
    phi_measured = property(lambda self: self.phi, doc="= phi")
    e1_measured = property(lambda self: self.e1, doc="= e1")
    e2_measured = property(lambda self: self.e2, doc="= e2")

    def as_dict(self) -> dict[str, np.ndarray]:
        """Every recorded signal as a dict name -> ndarray (as SimulationResult.as_dict)."""
        d = {n: getattr(self, n) for n in _SCALAR_COLUMNS + _MEASURED_COLUMNS}
        d["status"] = self.status
        for n in _OBSTACLE_COLUMNS:
            d[n] = getattr(self, n)
        d["active"] = self.active
        return d


class _ClosedLoop:
    """The controller in the p_d-centred frame, as the right-hand side and event vector."""

    def __init__(
        self,
        params: _core.ControllerParams,
        reference: Any,
        obstacles: Sequence[_core.Obstacle],
        t0: float,
        initial_pose: np.ndarray,
    ) -> None:
        p = params.copy()
        p.max_obstacles = max(int(p.max_obstacles), len(obstacles))
        self.params = p
        self.ctrl = _core.Controller(p)
        self.ref = _core.Trajectory(reference)
        self.obstacles = [o.__copy__() for o in obstacles]
        self._pos = [np.asarray(o.position, dtype=float).copy() for o in self.obstacles]
        self._vel = [np.asarray(o.velocity, dtype=float).copy() for o in self.obstacles]
        self._now = [o.__copy__() for o in self.obstacles]
        self.kappa = np.array([p.kappa_1, p.kappa_1, p.kappa_2, p.kappa_2])
        self.flexible = p.method != _core.Method.inflexible
        self.q_max = float(p.q_max)
        self.e1_min = float(p.e1_min)
        self.nfev = 0
        pd, vd = self.ref.sample(t0)
        self.reset_report = self.ctrl.reset(
            t0, initial_pose, pd, vd, [o.at(t0) for o in self.obstacles]
        )
        self.y0 = np.array(
            [pd[0] - initial_pose[0], pd[1] - initial_pose[1], initial_pose[2], 0, 0, 0, 0],
            dtype=float,
        )
        self.last_status = 0

    def _evaluate(self, t: float, y: np.ndarray) -> tuple[np.ndarray, Any]:
        """Evaluate the controller at (t, y); returns (p_d', command)."""
        pd, vd = self.ref.sample(t)
        for o, p0, v in zip(self._now, self._pos, self._vel):
            o.position = p0 + v * t - pd
        self.ctrl.set_eta(np.maximum(y[3:7], 0.0))
        cmd = self.ctrl.evaluate(t, (-y[0], -y[1], y[2]), (0.0, 0.0), vd, self._now)
        self.last_status = int(cmd.status)
        return vd, cmd

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        self.nfev += 1
        if not np.all(np.isfinite(y)):
            return np.full(7, np.nan)
        vd, cmd = self._evaluate(t, y)
        if self.last_status & _ZERO_COMMAND:
            return np.full(7, np.nan)
        u, w = cmd.u, cmd.w
        out = np.empty(7)
        out[0] = vd[0] - u * math.cos(y[2])
        out[1] = vd[1] - u * math.sin(y[2])
        out[2] = w
        if self.flexible:
            d = self.ctrl.diagnostics
            # tau + sigma (sigma: the safe law's absorber, 0 otherwise; tau + 0 == tau exactly)
            drive = (d.tau_bounds + d.sigma_bounds) - self.kappa * y[3:7]
            # eq. (7) with the raw eta (a linear continuation below 0 that pulls eta back to 0);
            # a gain is inf at or beyond a bound: inf * 0 would be NaN.
            with np.errstate(invalid="ignore"):
                out[3:7] = np.where(drive == 0.0, 0.0, d.gains * drive)
        else:
            out[3:7] = 0.0
        return out

    def events(self, t: float, y: np.ndarray) -> np.ndarray:
        """(q_max - |q_1|, q_max - |q_2|, cos(e2), e1 - e1_min); > 0 inside every limit."""
        if not np.all(np.isfinite(y)):
            return np.full(4, np.nan)
        e1 = math.hypot(y[0], y[1])
        cos_e2 = (y[0] * math.cos(y[2]) + y[1] * math.sin(y[2])) / e1 if e1 > 0.0 else 1.0
        self._evaluate(t, y)
        d = self.ctrl.diagnostics
        e, r, ll = d.e, d.ebar_r, d.ebar_l
        s = r + ll
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.where(s > 0.0, (2.0 * e - r + ll) / s, np.sign(e) + (e == 0.0))
        return np.array(
            [self.q_max - abs(q[0]), self.q_max - abs(q[1]), cos_e2, e1 - self.e1_min]
        )


def _solver_class(method: str | type) -> type:
    if isinstance(method, type):
        return method
    cls = getattr(scipy.integrate, method, None)
    if not (isinstance(cls, type) and issubclass(cls, scipy.integrate.OdeSolver)):
        raise ValueError(
            f"method = {method!r} is not a scipy.integrate OdeSolver; "
            "allowed: Radau, BDF, LSODA (stiff), RK45, RK23, DOP853"
        )
    return cls


def _first_crossing(
    loop: _ClosedLoop, interp: Any, t_old: float, t_new: float, g_old: np.ndarray,
    g_new: np.ndarray,
) -> tuple[float, int] | None:
    """Earliest time in (t_old, t_new] where an event goes from > 0 to <= 0, and its index."""
    crossed = np.flatnonzero((g_old > 0.0) & ~(g_new > 0.0))
    best: tuple[float, int] | None = None
    for i in crossed:
        if not np.isfinite(g_new[i]):
            root = t_new
        else:
            def g(tt: float, i: int = int(i)) -> float:
                return float(loop.events(tt, interp(tt))[i])

            eps = float(np.finfo(float).eps)
            root = brentq(g, t_old, t_new, xtol=4 * eps, rtol=4 * eps)
        if best is None or root < best[0]:
            best = (float(root), int(i))
    return best


def _classify(g_last: np.ndarray, kind: str, why: str) -> tuple[str, str]:
    """Kind and detail of a failure without a located event: the nearest limit if the last
    accepted state is within _NEAR_LIMIT of it (the solution runs into it), else ``kind``."""
    near = np.flatnonzero(g_last < _NEAR_LIMIT)
    if near.size:
        i = int(near[np.argmin(g_last[near])])
        return _EVENT_KIND[i], f"{_EVENT_DETAIL[i]} ({why})"
    return kind, why


def _sample_grid(t0: float, t_end: float, sample_dt: float) -> np.ndarray:
    n = int(math.floor((t_end - t0) / sample_dt + 1e-9))
    ts = t0 + sample_dt * np.arange(n + 1)
    if t_end - ts[-1] > 1e-9 * max(1.0, abs(t_end)):
        ts = np.append(ts, t_end)
    else:
        ts[-1] = t_end
    return ts


def _record(
    loop: _ClosedLoop, ts: np.ndarray, ys: np.ndarray
) -> dict[str, np.ndarray]:
    """Re-evaluate the controller at every sample and collect the SimulationResult columns."""
    n, m = ts.size, len(loop.obstacles)
    cols = {k: np.empty(n) for k in _SCALAR_COLUMNS}
    obs = {k: np.empty((n, m)) for k in _OBSTACLE_COLUMNS}
    active = np.zeros((n, m), dtype=bool)
    status = np.zeros(n, dtype=np.uint32)
    pd_all, _ = loop.ref.sample_many(ts)
    pd_all = np.asarray(pd_all, dtype=float).reshape(n, 2)
    for k in range(n):
        t = float(ts[k])
        y = ys[:, k]
        _, cmd = loop._evaluate(t, y)
        d = loop.ctrl.diagnostics
        status[k] = int(cmd.status)
        row = d.record()
        for name in _SCALAR_COLUMNS:
            cols[name][k] = row[name]
        if m:
            if d.n_obstacles == m:
                for name in _OBSTACLE_COLUMNS:
                    obs[name][k] = getattr(d, name)
                active[k] = d.active
            else:  # zero command: no rows (as SimulationResult)
                for v in obs.values():
                    v[k] = np.nan
    cols["t"] = ts.copy()
    cols["x"] = pd_all[:, 0] - ys[0]
    cols["y"] = pd_all[:, 1] - ys[1]
    cols["phi"] = ys[2].copy()
    out: dict[str, np.ndarray] = dict(cols)
    out.update(obs)
    out["active"] = active
    out["status"] = status
    return out


def _check_times(t0: float, t_final: float, sample_dt: float,
                 max_step: float) -> tuple[float, float]:
    """(t0, t_final) as floats; ValueError naming the option that is out of range."""
    t0 = float(t0)
    t_final = float(t_final)
    if not (math.isfinite(t0) and math.isfinite(t_final) and t_final > t0):
        raise ValueError(f"t_final = {t_final} must be finite and > t0 = {t0}")
    if not (math.isfinite(sample_dt) and sample_dt > 0.0):
        raise ValueError(f"sample_dt = {sample_dt} is out of range; allowed: (0, inf)")
    if not (max_step > 0.0):
        raise ValueError(f"max_step = {max_step} is out of range; allowed: (0, inf]")
    return t0, t_final


def _integrate(
    loop: _ClosedLoop, solver: Any, t0: float, t_final: float,
    progress: Callable[[float], Any] | None,
) -> tuple[list[float], list[Any], str | None, str | None, float, int]:
    """Step the solver until t_final or the first terminal event (located on the dense output).

    Returns the accepted times and their interpolants, the failure kind and detail (None when
    the run completed), the end time and the number of accepted steps.
    """
    ts: list[float] = [t0]
    interpolants: list[Any] = []
    g_old = loop.events(t0, loop.y0)
    kind: str | None = None
    detail: str | None = None
    t_end = t_final
    steps = 0
    at_start = np.flatnonzero(~(g_old > 0.0))
    if at_start.size:  # already at a limit (e.g. |e2(t0)| >= pi/2 inside a wide e2 band)
        i = int(at_start[0])
        kind, detail, t_end = _EVENT_KIND[i], _EVENT_DETAIL[i] + " at t0", t0
    while kind is None:
        message = solver.step()
        if solver.status == "failed":
            t_end = float(solver.t)
            kind, detail = _classify(g_old, "solver_failure", f"solver: {message}")
            break
        steps += 1
        t_old, t_new = float(solver.t_old), float(solver.t)
        interp = solver.dense_output()
        y_new = solver.y
        if not np.all(np.isfinite(y_new)):
            t_end = t_old
            kind, detail = _classify(g_old, "nonfinite", f"non-finite state at t = {t_new}")
            break
        interpolants.append(interp)
        ts.append(t_new)
        g_new = loop.events(t_new, y_new)
        if loop.last_status & _ZERO_COMMAND:
            t_end = t_new
            kind, detail = _classify(
                g_old, "nonfinite", f"zero command ({_core.status.to_string(loop.last_status)})"
            )
            break
        hit = _first_crossing(loop, interp, t_old, t_new, g_old, g_new)
        if hit is not None:
            t_end, i = hit
            kind, detail = _EVENT_KIND[i], _EVENT_DETAIL[i]
            break
        g_old = g_new
        if progress is not None:
            progress(t_new)
        if solver.status == "finished":
            t_end = t_new
            break
    if progress is not None:
        progress(t_end)

    return ts, interpolants, kind, detail, t_end, steps


def simulate_continuous(
    params: _core.ControllerParams,
    reference: Any,
    obstacles: Sequence[_core.Obstacle] | None,
    initial_pose: Any,
    *,
    t0: float = 0.0,
    t_final: float = 300.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    method: str | type = "Radau",
    max_step: float = math.inf,
    sample_dt: float = 0.01,
    progress: Callable[[float], Any] | None = None,
) -> ContinuousResult:
    """Solve the closed loop as an ODE from ``t0`` to ``t_final`` (see the module docstring).

    ``reference``: a Trajectory or any type it holds (Sinusoid, Line, ...). ``obstacles``:
    Obstacle objects whose ``position`` is the centre at t = 0 (constant velocity).
    ``initial_pose``: [x, y, phi]. ``rtol``, ``atol``, ``max_step``: passed to the solver
    (``atol`` applies to xe, ye [m], phi [rad] and eta alike). ``method``: a
    ``scipy.integrate.OdeSolver`` name or class. ``sample_dt`` [s]: spacing of the recorded
    rows. ``progress(t)`` is called after every accepted step.

    Raises ValueError for invalid options, parameters, obstacles or an initial state outside
    the funnels (as :func:`safetrack.simulate`).
    """
    wall0 = time.perf_counter()
    t0, t_final = _check_times(t0, t_final, sample_dt, max_step)
    solver_cls = _solver_class(method)
    pose = np.asarray(initial_pose, dtype=float).reshape(3)
    obstacles = list(obstacles) if obstacles is not None else []
    for k, o in enumerate(obstacles):
        if not isinstance(o, _core.Obstacle):
            raise TypeError(f"obstacles[{k}] is {type(o).__name__}, expected Obstacle")
    loop = _ClosedLoop(params, reference, obstacles, t0, pose)

    solver = solver_cls(
        loop.rhs, t0, loop.y0, t_final, rtol=rtol, atol=atol, max_step=max_step
    )
    ts, interpolants, kind, detail, t_end, steps = _integrate(loop, solver, t0, t_final,
                                                             progress)

    grid = _sample_grid(t0, t_end, sample_dt)
    if interpolants:
        ys = np.asarray(OdeSolution(ts, interpolants)(grid), dtype=float).reshape(7, grid.size)
    else:
        ys = np.repeat(loop.y0[:, None], grid.size, axis=1)
    ys[:, 0] = loop.y0  # exact initial state
    cols = _record(loop, grid, ys)
    completed = kind is None
    failure_status = 0
    if not completed:
        failure_status = int(cols["status"][-1]) | _KIND_BIT.get(str(kind), 0)
    final_pose = np.array([cols["x"][-1], cols["y"][-1], cols["phi"][-1]])
    return ContinuousResult(
        **cols,
        n_obstacles=len(obstacles),
        completed=completed,
        failure_status=failure_status,
        failure_time=0.0 if completed else float(t_end),
        final_pose=final_pose,
        reset_report=loop.reset_report,
        steps=steps,
        failure_kind=kind,
        failure_detail=detail,
        nfev=int(solver.nfev),
        njev=int(solver.njev),
        nlu=int(solver.nlu),
        wall_time=time.perf_counter() - wall0,
        solver=solver_cls.__name__,
        rtol=float(np.max(rtol)),
        atol=float(np.max(atol)),
    )
