"""Latency of safetrack-bridge over LCM: pose publication -> command receipt, against LCM's own
round trip measured on the same packets (prints figures; exits 1 when a target is missed with
--check).

Per rate (120 Hz and 1 kHz by default, 10 s each after a 0.5 s warm-up):

- this process publishes ``mocap_frame_t`` frames on MOCAP at the rate (the poses of
  ``safetrack.simulate`` of the experiment scenario at dt = 1 / rate, so that the bridge computes
  what it would in the closed loop; pre-encoded, stamped with the wall clock), on its own
  loopback udpm port;
- ``safetrack-bridge`` (the installed one, or $SAFETRACK_BRIDGE) answers each frame with a
  ``wheel_command_t`` carrying the frame's utime;
- a minimal C echo (compiled here against the lcm wheel's liblcm: ``lcm_handle`` + ``lcm_publish``
  of the received bytes) republishes every MOCAP packet on MOCAP_ECHO -- LCM's own round trip
  through a second process, the reference;
- latency = perf_counter at command (echo) receipt - perf_counter just before ``publish``, both
  in this process; "lost" = frames without a command (echo) by the end. The bridge's own
  ``latency_us`` (pose receipt -> command published, controller_status_t) is reported too.

Both replies are handled by the same Python loop, so each may wait for the other's handling
(~10 us); the added latency is the difference of the medians.

Targets (issue 4): the bridge adds at most 50 us to LCM's median, p99 at most 500 us, no loss at
1 kHz on a quiet machine.

Usage: python benchmarks/bench_latency.py [--duration S] [--rates 120,1000] [--json FILE] [--check]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import safetrack as st
from safetrack.lab.hil import bridge_path, free_udpm_port, udpm_url
from safetrack.lcmtypes import controller_status_t, mocap_frame_t, mocap_pose_t
from safetrack.scenarios import get_scenario

ECHO_C = r"""
#include <lcm/lcm.h>
#include <stdio.h>
static lcm_t* g;
static const char* out;
static void on(const lcm_recv_buf_t* rb, const char* ch, void* u) {
  (void)ch; (void)u;
  lcm_publish(g, out, rb->data, rb->data_size);
}
int main(int argc, char** argv) {
  if (argc != 4) { fprintf(stderr, "usage: echo URL IN OUT\n"); return 2; }
  g = lcm_create(argv[1]);
  if (!g) return 1;
  out = argv[3];
  lcm_subscribe(g, argv[2], on, NULL);
  while (lcm_handle(g) == 0) {}
  lcm_destroy(g);
  return 0;
}
"""

TARGET_ADDED_MEDIAN_US = 50.0
TARGET_P99_US = 500.0


def _version(dist: str) -> str:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # noqa: BLE001 - metadata absent
        return "?"


def machine() -> str:
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"{platform.system()} {platform.release()} {platform.machine()}, "
            f"{model or platform.processor()}, nproc {os.cpu_count()}, load "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, Python {platform.python_version()}, "
            f"lcm {_version('lcm')}, safetrack "
            f"{getattr(st, '__version__', '?')}")


def build_echo(work: Path) -> Path:
    site = Path(lcm.__file__).resolve().parent.parent
    src = work / "lcm_echo.c"
    exe = work / "lcm_echo"
    src.write_text(ECHO_C)
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("no C compiler (cc) for the LCM echo reference")
    subprocess.run([cc, "-O2", "-o", str(exe), str(src), f"-I{site / 'include'}",
                    f"-L{site / 'lib'}", "-llcm", f"-Wl,-rpath,{site / 'lib'}"], check=True)
    return exe


def frames_for(rate: float, n: int, utime0: int) -> list[bytes]:
    """n pre-encoded frames: the simulated closed loop's robot poses at dt = 1 / rate, frame k
    stamped utime0 + k / rate."""
    sc = get_scenario("experiment", preset="robust")
    t_final = min(n / rate, sc.t_final - sc.t0)
    res = st.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                      t_final=t_final, dt=1.0 / rate, integrator="exact", stop_on=0)
    x, y, phi = np.asarray(res.x), np.asarray(res.y), np.asarray(res.phi)
    out: list[bytes] = []
    period_us = 1e6 / rate
    for k in range(n):
        i = min(k, len(x) - 1)
        b = mocap_pose_t()
        b.utime = utime0 + int(round(k * period_us))
        b.seq = k
        b.body = "robot"
        b.position = [float(x[i]), float(y[i]), 0.0]
        b.orientation = [float(np.cos(phi[i] / 2)), 0.0, 0.0, float(np.sin(phi[i] / 2))]
        b.valid = True
        f = mocap_frame_t()
        f.utime, f.seq, f.nbodies, f.bodies = b.utime, k, 1, [b]
        out.append(bytes(f.encode()))
    return out


def summary(a: np.ndarray) -> dict[str, float | None]:
    a = a[np.isfinite(a)]
    if not a.size:
        return {"median": None, "p99": None, "max": None, "n": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def run_rate(rate: float, duration: float, warmup: float, echo_exe: Path,
             bridge: Path, config: Path, bridge_args: tuple[str, ...] = ()) -> dict[str, Any]:
    url = udpm_url(free_udpm_port())
    lc = lcm.LCM(url)
    n_warm = int(round(warmup * rate))
    n = n_warm + int(round(duration * rate))
    sent = np.full(n, np.nan)
    got_cmd = np.full(n, np.nan)
    got_echo = np.full(n, np.nan)
    index: dict[int, int] = {}
    statuses: list[bytes] = []

    def on_command(_ch: str, data: bytes) -> None:
        now = time.perf_counter()
        k = index.get(int.from_bytes(data[8:16], "big", signed=True))
        if k is not None and np.isnan(got_cmd[k]):
            got_cmd[k] = now

    def on_echo(_ch: str, data: bytes) -> None:
        now = time.perf_counter()
        k = index.get(int.from_bytes(data[8:16], "big", signed=True))
        if k is not None and np.isnan(got_echo[k]):
            got_echo[k] = now

    lc.subscribe("WHEEL_COMMAND", on_command)
    lc.subscribe("MOCAP_ECHO", on_echo)
    lc.subscribe("CONTROLLER_STATUS", lambda _c, d: statuses.append(d))
    procs = [
        subprocess.Popen([str(bridge), "--config", str(config), "--lcm-url", url, "--quiet",
                          *bridge_args]),
        subprocess.Popen([str(echo_exe), url, "MOCAP", "MOCAP_ECHO"]),
    ]
    fd = lc.fileno()

    def handle_until(deadline: float) -> None:
        while True:
            left = deadline - time.perf_counter()
            if left <= 0:
                return
            if select.select([fd], [], [], left)[0]:
                lc.handle()

    gc.disable()  # no collector pauses in the measuring loop
    try:
        handle_until(time.perf_counter() + 1.0)  # bridge and echo up
        # Frame k is measured at start + k / rate: its utime is that instant's wall clock.
        start = time.perf_counter() + 1.0
        utime0 = time.time_ns() // 1000 + 1_000_000
        frames = frames_for(rate, n, utime0)
        index.update({int.from_bytes(f[8:16], "big", signed=True): k
                      for k, f in enumerate(frames)})
        handle_until(start - 0.05)
        period = 1.0 / rate
        for k in range(n):
            handle_until(start + k * period)
            sent[k] = time.perf_counter()
            lc.publish("MOCAP", frames[k])
        handle_until(time.perf_counter() + 0.3)
    finally:
        gc.enable()
        for p in procs:
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5.0)
    m = slice(n_warm, n)
    cmd = (got_cmd[m] - sent[m]) * 1e6
    echo = (got_echo[m] - sent[m]) * 1e6
    bridge_lat = []
    for d in statuses:
        s = controller_status_t.decode(d)
        if s.latency_us >= 0 and int(s.utime) in index and index[int(s.utime)] >= n_warm:
            bridge_lat.append(float(s.latency_us))
    lateness = (sent[m] - (start + np.arange(n_warm, n) * period)) * 1e6
    return {
        "rate_hz": rate,
        "frames": int(n - n_warm),
        "command": summary(cmd),
        "echo": summary(echo),
        "bridge_internal": summary(np.asarray(bridge_lat)),
        "lost_commands": int(np.count_nonzero(np.isnan(got_cmd[m]))),
        "lost_echo": int(np.count_nonzero(np.isnan(got_echo[m]))),
        "publish_lateness_p99_us": float(np.percentile(lateness, 99)),
        "url": url,
    }


def fmt(v: float | None) -> str:
    return "   n/a" if v is None else f"{v:6.0f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per rate (default 10)")
    ap.add_argument("--warmup", type=float, default=0.5, help="seconds not counted (default 0.5)")
    ap.add_argument("--rates", default="120,1000", help="comma-separated rates [Hz]")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    ap.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    ap.add_argument("--spin-window", type=float, default=None,
                    help="the bridge's busy-poll window [s] (default: the config's, "
                         "lcm.spin_window = 0.0005; 0 = never spin)")
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",") if r.strip()]
    sc = get_scenario("experiment")
    config = Path(str(sc.source))
    bridge = bridge_path()
    bridge_args: tuple[str, ...] = ()
    if args.spin_window is not None:
        bridge_args = ("--spin-window", repr(args.spin_window))
    print(f"machine : {machine()}")
    print(f"bridge  : {bridge} (scenario experiment, preset from its file, on_pose, spin window "
          f"{'from the config' if args.spin_window is None else f'{args.spin_window} s'})")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        echo = build_echo(Path(tmp))
        for rate in rates:
            results.append(run_rate(rate, args.duration, args.warmup, echo, bridge, config,
                                    bridge_args))
    print(f"\n{'rate':>6} {'frames':>7}  {'bridge: median':>14} {'p99':>6} {'max':>6} {'lost':>5}"
          f"  {'LCM echo: median':>16} {'p99':>6} {'lost':>5}  {'added':>6}  "
          f"{'in bridge: median':>17} {'p99':>6}   [us]")
    ok = True
    for r in results:
        c, e, b = r["command"], r["echo"], r["bridge_internal"]
        added = (c["median"] - e["median"]) if c["median"] is not None and e["median"] is not None \
            else None
        r["added_median_us"] = added
        print(f"{r['rate_hz']:6.0f} {r['frames']:7d}  {fmt(c['median']):>14} {fmt(c['p99'])} "
              f"{fmt(c['max'])} {r['lost_commands']:5d}  {fmt(e['median']):>16} {fmt(e['p99'])} "
              f"{r['lost_echo']:5d}  {fmt(added)}  {fmt(b['median']):>17} {fmt(b['p99'])}")
        miss = []
        if added is None or added > TARGET_ADDED_MEDIAN_US:
            miss.append(f"added median > {TARGET_ADDED_MEDIAN_US:.0f} us")
        if c["p99"] is None or c["p99"] > TARGET_P99_US:
            miss.append(f"p99 > {TARGET_P99_US:.0f} us")
        if r["rate_hz"] >= 1000 and r["lost_commands"]:
            miss.append("loss at 1 kHz")
        r["targets_met"] = not miss
        ok = ok and not miss
        print(f"       targets: {'met' if not miss else 'MISSED: ' + ', '.join(miss)} "
              f"(publisher lateness p99 {r['publish_lateness_p99_us']:.0f} us)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"machine": machine(), "results": results}, indent=2))
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
