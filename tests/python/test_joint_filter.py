"""The joint (u, w) CBF row and the exact two-variable filter, through the bindings.

The filter is compared with OSQP (an iterative QP solver, run to high accuracy with polishing) on
randomized instances, including parallel, duplicate and zero rows, infeasible sets and zero or
infinite limits: a feasible answer must be OSQP's optimum; an infeasible instance must be one OSQP
declares primal infeasible, the first dropped row must make the rows before it infeasible, and
the answer must be OSQP's optimum over the rows that were kept. SAFETRACK_PY_TEST_COUNT sets the
number of instances (default 100000).
"""

from __future__ import annotations

import math
import os

import numpy as np
import osqp
import pytest
import safetrack as st
from scipy import sparse

INF = math.inf
COUNT = int(os.environ.get("SAFETRACK_PY_TEST_COUNT", "100000"))


# --------------------------------------------------------------------------------------------
# The CBF row
# --------------------------------------------------------------------------------------------


def h_definition(pose: np.ndarray, centre: np.ndarray, o: st.Obstacle) -> float:
    th = pose[2] - math.atan2(centre[1] - pose[1], centre[0] - pose[0])
    d2 = float(np.sum((pose[:2] - centre) ** 2))
    return d2 - o.beta * math.cos(th) ** 2 - o.safe_radius() ** 2


def test_joint_row_derivative_and_one_variable_row() -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        pose = np.array([*rng.uniform(-20, 20, 2), rng.uniform(-4, 4)])
        o = st.Obstacle(
            [0.0, 0.0],
            velocity=rng.uniform(-1, 1, 2),
            radius=rng.uniform(0.2, 2),
            margin=rng.uniform(0, 2),
            beta=rng.uniform(0, 3),
        )
        d = rng.uniform(0.5, 15)
        a = rng.uniform(-math.pi, math.pi)
        o.position = pose[:2] + d * np.array([math.cos(a), math.sin(a)])
        u, w, alpha = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0, 2)
        row = st.cbf_joint_row(pose, o, alpha)
        eps = 1e-6
        hp = h_definition(st.integrate_exact(pose, u, w, eps), o.position + eps * o.velocity, o)
        hm = h_definition(st.integrate_exact(pose, u, w, -eps), o.position - eps * o.velocity, o)
        fd = (hp - hm) / (2 * eps)
        scale = 1 + 2 * d * (abs(u) + np.linalg.norm(o.velocity)) + o.beta * (abs(w) + 5 / d)
        assert abs(st.cbf_joint_h_dot(row, u, w, alpha) - fd) <= 1e-6 * scale
        one = st.cbf_row(pose, u, o, alpha)
        assert one.a == pytest.approx(row.a_w, abs=1e-12)
        assert one.b == pytest.approx(row.b - row.a_u * u, rel=1e-10, abs=1e-10)


def test_joint_rows_vectorised() -> None:
    pose = np.array([1.0, -2.0, 0.4])
    obstacles = [
        st.Obstacle([5.0, 1.0], velocity=[-0.2, 0.1], radius=1.0, margin=1.0),
        st.Obstacle([-3.0, -2.0], radius=0.5, margin=0.5, beta=2.0),
    ]
    h, a_u, a_w, b = st.cbf_joint_rows(pose, obstacles, 0.5)
    for arr in (h, a_u, a_w, b):
        assert isinstance(arr, np.ndarray) and arr.dtype == np.float64 and arr.shape == (2,)
    for k, o in enumerate(obstacles):
        r = st.cbf_joint_row(pose, o, 0.5)
        assert (h[k], a_u[k], a_w[k], b[k]) == (r.h, r.a_u, r.a_w, r.b)
    empty = st.cbf_joint_rows(pose, [], 0.5)
    assert all(e.shape == (0,) for e in empty)


# --------------------------------------------------------------------------------------------
# Configuration and input errors
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q_u": 0.0}, "q_u = 0 is out of range; allowed: [1e-9, 1e9]"),
        ({"q_w": -1.0}, "q_w = -1 is out of range; allowed: [1e-9, 1e9]"),
        ({"u_max": -0.5}, "u_max = -0.5 is out of range; allowed: [0, inf]"),
        ({"w_max": math.nan}, "w_max = nan is out of range; allowed: [0, inf]"),
        ({"tol": 1.0}, "tol = 1 is out of range; allowed: [1e-15, 1e-3]"),
        ({"capacity": -1}, "capacity = -1 is out of range; allowed: [0, 16777216]"),
    ],
)
def test_bad_configuration_names_parameter_value_range(kwargs: dict, message: str) -> None:
    args = {"capacity": 4, **kwargs}
    with pytest.raises(ValueError) as err:
        st.JointFilter(**args)
    assert str(err.value) == message
    with pytest.raises(ValueError) as err:
        st.JointFilter(st.JointFilterConfig(**args))
    assert str(err.value) == message


def test_bad_solve_inputs() -> None:
    f = st.JointFilter(capacity=2, u_max=1.0, w_max=1.0)
    with pytest.raises(ValueError, match="equal length"):
        f.solve(0.0, 0.0, [1.0], [1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match="3 rows exceed capacity = 2"):
        f.solve(0.0, 0.0, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"row 1 \(a_u = nan, a_w = 0.0, b = 0.0\) is not finite"):
        f.solve(0.0, 0.0, [0.0, math.nan], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="u_star = inf must be finite"):
        f.solve(INF, 0.0, [], [], [])


def test_result_fields_and_numpy_output() -> None:
    f = st.JointFilter(capacity=3, q_u=1.0, q_w=1.0, u_max=2.0, w_max=1.0)
    assert f.config.capacity == 3 and f.config.u_max == 2.0
    r = f.solve(1.0, 1.0, np.array([1.0, 1.0, -1.0]), [1.0, 0.0, -1.0], [1.0, 5.0, -3.0])
    assert r.u == pytest.approx(0.5) and r.w == pytest.approx(0.5)
    assert isinstance(r.row_state, np.ndarray) and r.row_state.dtype == np.uint8
    assert list(r.row_state) == [
        int(st.JointRowState.active),
        int(st.JointRowState.inactive),
        int(st.JointRowState.dropped),
    ]
    assert not r.feasible and r.dropped == 1 and r.active == 1 and r.violated == 1
    assert r.max_violation == pytest.approx(2.0)
    assert not r.row_state.flags.writeable
    assert "JointFilterResult(u=" in repr(r)
    untouched = f.solve(0.25, -0.5, [1.0], [1.0], [1.0])
    assert (untouched.u, untouched.w, untouched.modified) == (0.25, -0.5, False)


# --------------------------------------------------------------------------------------------
# Randomized comparison with OSQP
# --------------------------------------------------------------------------------------------


class OsqpProblem:
    """One OSQP workspace per row count m: the sparsity pattern is fixed, values are updated."""

    def __init__(self, m: int) -> None:
        self.m = m
        pattern = np.ones((m + 2, 2))
        self.a = sparse.csc_matrix(pattern)
        self.a.data[:] = 1.0  # explicit entries for every coefficient (zeros stay stored)
        p = sparse.csc_matrix(np.eye(2))
        self.solver = osqp.OSQP()
        self.solver.setup(
            p,
            np.zeros(2),
            self.a,
            -np.ones(m + 2),
            np.ones(m + 2),
            eps_abs=1e-9,
            eps_rel=1e-9,
            eps_prim_inf=1e-9,
            eps_dual_inf=1e-9,
            max_iter=50000,
            warm_starting=False,
            polishing=True,
            polish_refine_iter=10,
            verbose=False,
            check_termination=25,
            adaptive_rho=True,
        )

    def solve(
        self,
        q: tuple[float, float],
        target: tuple[float, float],
        rows: np.ndarray,
        box: tuple[float, float],
        enforce: np.ndarray,
    ) -> tuple[str, np.ndarray]:
        m = self.m
        dense = np.vstack([rows[:, :2], np.eye(2)])
        # CSC stores column by column: column 0 then column 1.
        ax = np.concatenate([dense[:, 0], dense[:, 1]])
        lower = np.concatenate([np.full(m, -np.inf), [-box[0], -box[1]]])
        upper = np.concatenate([np.where(enforce, rows[:, 2], np.inf), [box[0], box[1]]])
        self.solver.update(
            Px=np.array([2 * q[0], 2 * q[1]]),
            q=np.array([-2 * q[0] * target[0], -2 * q[1] * target[1]]),
            Ax=ax,
            l=lower,
            u=upper,
        )
        res = self.solver.solve(raise_error=False)
        return res.info.status, np.asarray(res.x, dtype=float)


def random_instance(rng: np.random.Generator, m: int) -> dict:
    def limit() -> float:
        c = rng.uniform()
        return INF if c < 0.2 else (0.0 if c < 0.25 else float(np.exp(rng.uniform(-2.5, 2))))

    q = (float(np.exp(rng.uniform(-3, 3))), float(np.exp(rng.uniform(-3, 3))))
    box = (limit(), limit())
    scale = float(np.exp(rng.uniform(-1, 2.5)))
    target = (float(rng.uniform(-scale, scale)), float(rng.uniform(-scale, scale)))
    rows = np.empty((m, 3))
    shift = rng.uniform(-2, 1)
    for k in range(m):
        c = rng.uniform()
        if k > 0 and c < 0.1:  # parallel / anti-parallel to an earlier row
            j = rng.integers(0, k)
            s = rng.choice([-1, 1]) * np.exp(rng.uniform(-2, 2))
            rows[k, :2] = s * rows[j, :2]
            rows[k, 2] = s * (rows[j, 2] + rng.uniform(-1, 1))
        elif k > 0 and c < 0.15:  # duplicate
            rows[k] = rows[rng.integers(0, k)]
        elif c < 0.2:  # zero row
            rows[k] = [0.0, 0.0, rng.uniform(-1, 1)]
        else:
            rows[k, :2] = rng.uniform(-2, 2, 2)
            rows[k, 2] = rng.uniform(-1.5, 3) + shift
    return {"q": q, "box": box, "target": target, "rows": rows}


def test_against_osqp_randomized() -> None:
    rng = np.random.default_rng(20261215)
    max_m = 8
    workspaces = {m: OsqpProblem(m) for m in range(1, max_m + 1)}
    filters: dict[tuple, st.JointFilter] = {}
    counts = {"feasible": 0, "infeasible": 0, "skipped": 0}
    failures: list[str] = []
    for i in range(COUNT):
        m = int(rng.integers(1, max_m + 1))
        inst = random_instance(rng, m)
        q, box, target, rows = inst["q"], inst["box"], inst["target"], inst["rows"]
        key = (q, box)
        f = filters.get(key)
        if f is None:
            if len(filters) > 64:
                filters.clear()
            f = filters[key] = st.JointFilter(
                capacity=max_m, q_u=q[0], q_w=q[1], u_max=box[0], w_max=box[1]
            )
        r = f.solve(target[0], target[1], rows[:, 0], rows[:, 1], rows[:, 2])
        kept = r.row_state != int(st.JointRowState.dropped)
        osqp_box = (min(box[0], 1e30), min(box[1], 1e30))
        ws = workspaces[m]
        status, x = ws.solve(q, target, rows, osqp_box, kept)
        scale = 1 + abs(target[0]) + abs(target[1])
        where = f"instance {i}: q={q} box={box} target={target} rows={rows.tolist()}"
        if status == "maximum iterations reached":
            counts["skipped"] += 1  # OSQP did not converge: nothing to compare with
        elif status not in ("solved", "solved inaccurate"):
            failures.append(f"OSQP {status} on the kept rows; {where}")
        else:
            dist = math.hypot(r.u - x[0], r.w - x[1])
            if dist > 2e-5 * (scale + abs(x[0]) + abs(x[1])):
                failures.append(f"distance {dist} to OSQP {x.tolist()} vs ({r.u}, {r.w}); {where}")
        if r.feasible:
            counts["feasible"] += 1
        else:
            # The instance is infeasible, and so is the first dropped row with the rows before it.
            first = int(np.argmax(~kept))
            before = np.arange(m) <= first
            if rows[first, 0] == 0.0 and rows[first, 1] == 0.0:
                counts["infeasible"] += 1  # a zero row with b < 0: nothing for OSQP to decide
            else:
                status_first, _ = ws.solve(q, target, rows, osqp_box, before)
                status_all, _ = ws.solve(q, target, rows, osqp_box, np.ones(m, dtype=bool))
                if status_all == "primal infeasible" and status_first == "primal infeasible":
                    counts["infeasible"] += 1
                elif {status_all, status_first} & {
                    "primal infeasible inaccurate",
                    "maximum iterations reached",
                }:
                    counts["skipped"] += 1
                else:
                    failures.append(f"OSQP says {status_all} / {status_first}; {where}")
        if len(failures) > 5:
            break
    print(f"OSQP comparison: {counts} of {COUNT} instances")
    assert not failures, "\n".join(failures)
    assert counts["feasible"] > COUNT // 5
    assert counts["infeasible"] > COUNT // 10
    assert counts["skipped"] < COUNT // 200 + 1
