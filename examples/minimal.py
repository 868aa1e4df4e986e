"""Minimal closed loop in Python: the twin of examples/minimal.cpp."""

from __future__ import annotations

import numpy as np
import safetrack as st

params = st.ControllerParams(  # the shipped `safe` preset (paper.toml; the default)
    method=st.Method.safe, perf_1=st.PerformanceParams(rho_0=13.0, rho_inf=0.2, mu=0.2),
    tau_scale=[0.0, 0.0, 0.0, 0.0], cos_e2_min=0.5, surge_weight=1e4, standoff_rate_ratio=2.0,
    standoff_heading_jitter=0.05, return_rate=2.0, u_max=3.0, w_max=2.0)
controller = st.Controller(params)  # ValueError names a bad parameter, its value and range

reference = st.Sinusoid()  # p_d(t) = (0.5 t, -10 sin(0.05 t))
obstacles = [st.Obstacle([40.0, 5.0], radius=1.5, margin=2.5),
             st.Obstacle([70.0, -10.0], radius=1.5, margin=2.5)]
pose = np.array([-10.0, -8.0, np.pi / 2])
dt = 1e-3
controller.reset(0.0, pose, *reference.sample(0.0), obstacles)
min_h = np.inf
for k in range(200_000):  # 200 s
    t = k * dt
    cmd = controller.step(t, pose, *reference.sample(t), obstacles, dt)
    if cmd.status & st.status.guarantee_lost:
        print(f"t={t:.3f} {st.status.to_string(cmd.status)}")
    min_h = min(min_h, controller.diagnostics.h.min())
    pose = st.integrate_rk4(pose, cmd.u, cmd.w, dt)  # your robot here
d = controller.diagnostics
print(f"e1 = {d.e[0]:.3f} m, e2 = {d.e[1]:.4f} rad, min h over the run = {min_h:.4f} m^2")
