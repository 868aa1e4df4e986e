"""Reading LCM logs of safetrack-bridge runs: decoding, summary and replay.

:func:`read_log` decodes an ``lcm-logger`` file into numpy arrays: the bridge's telemetry
(``safetrack_msgs.controller_status_t``), its wheel commands
(``safetrack_msgs.wheel_command_t``) and the motion capture (``safetrack_msgs.mocap_frame_t``
frames or ``safetrack_msgs.mocap_pose_t`` samples), plus the arena's noiseless ``ARENA_TRUTH``
frames when present. A message is recognised by its type fingerprint, so any channel names work;
when several channels carry the same type, the roles are picked by name (``CONTROLLER_STATUS``,
``WHEEL_COMMAND``, ``MOCAP``, ``MOCAP_POSE``, ``ARENA_TRUTH``; override with
``channels={"mocap": "OPTITRACK", ...}``), else the busiest channel. Packets that do not decode
(a wrong fingerprint, truncated) are counted, not fatal.

The figures of a log are drawn by :func:`safetrack.plotting.log.plot_log`.

Times: ``t`` of the telemetry is the controller time (scenario t0 + pose utime offset);
``log_time`` is the logger's receive time [s] since the first event of the log.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np

from ..metrics import band_margin
from .shared import latency_summary, lcm_types

PathLike = Union[str, "os.PathLike[str]"]

#: Bridge status bits (``status >> 16``; bridge_core.hpp, namespace bridge_status), from the
#: BRIDGE_* constants of ``wheel_command_t`` (lcm_types/wheel_command_t.lcm).
BRIDGE_BITS: dict[str, int] = {
    name: bit >> 16 for name, bit in lcm_types().BRIDGE_BITS.items()
}
#: Bridge bits after which the command is zero (the status then carries counters only):
#: ``wheel_command_t.ZERO_COMMAND_BITS`` (bridge_status::zero_command, checked at compile time).
BRIDGE_ZERO_COMMAND: int = int(lcm_types().wheel_command_t.ZERO_COMMAND_BITS) >> 16
BRIDGE_SHIFT = 16

#: Default channel of each role (the bridge's and the arena's defaults).
DEFAULT_CHANNELS: dict[str, str] = {
    "status": "CONTROLLER_STATUS",
    "command": "WHEEL_COMMAND",
    "mocap": "MOCAP",
    "mocap_pose": "MOCAP_POSE",
    "truth": "ARENA_TRUTH",
}
#: The LCM type of each role.
ROLE_TYPES: dict[str, str] = {
    "status": "controller_status_t",
    "command": "wheel_command_t",
    "mocap": "mocap_frame_t",
    "mocap_pose": "mocap_pose_t",
    "truth": "mocap_frame_t",
}
_COUNTERS = ("poses_received", "poses_rejected", "out_of_order", "decode_errors",
             "watchdog_trips", "inputs_rejected", "reset_failures", "allocations",
             "missed_frames", "time_rejected", "implausible", "resyncs", "source_conflicts")


def bridge_bits_to_string(bits: int) -> str:
    """'none' or the names of the set bridge bits (``status >> 16``) joined by '|'."""
    names = [n for n, b in BRIDGE_BITS.items() if bits & b]
    return "|".join(names) if names else "none"


def yaw_from_quaternion(q: Any) -> np.ndarray:
    """Yaw of (w, x, y, z) quaternions (rows): atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2), the
    bridge's formula (independent of the norm)."""
    a = np.asarray(q, dtype=float).reshape(-1, 4)
    w, x, y, z = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    return np.arctan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


# ------------------------------------------------------------------------------- records ---


def telemetry_columns() -> tuple[list[str], list[str]]:
    """(scalar, per-obstacle) step-record columns that ``controller_status_t`` carries under the
    same names: the float columns of ``SimulationResult.schema()`` (SAFETRACK_STEP_COLUMNS and
    SAFETRACK_OBSTACLE_COLUMNS of simulator.hpp); the bridge fills the message from that list."""
    from .._core import SimulationResult

    rows = [r for r in SimulationResult.schema() if r["dtype"] == "float64"]
    return ([str(r["name"]) for r in rows if not r["per_obstacle"]],
            [str(r["name"]) for r in rows if r["per_obstacle"]])


@dataclass
class StatusLog:
    """controller_status_t messages, one row each. The step-record signals are in ``columns``
    under their column names (:func:`telemetry_columns`: t, x, y, phi, e1, e2, e1_upper, ...,
    eta_1r, ..., u, w, ...; the per-obstacle h, distance, cbf_a, cbf_b as (N, max nobstacles),
    NaN-padded) and read as attributes: ``log.status.e1``, ``log.status.h``."""

    log_utime: np.ndarray  #: logger receive time [us since the epoch]
    utime: np.ndarray
    seq: np.ndarray
    columns: dict[str, np.ndarray]  #: step-record column name -> values
    p_d: np.ndarray  #: (N, 2) reference position used [m]
    v_d: np.ndarray  #: (N, 2) reference velocity used [m/s]
    nobstacles: np.ndarray
    status: np.ndarray
    compute_us: np.ndarray
    latency_us: np.ndarray
    pose_age_us: np.ndarray
    counters: dict[str, np.ndarray]

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("__") or name == "columns":  # copy / pickle before __init__
            raise AttributeError(name)
        try:
            return self.columns[name]
        except KeyError:
            raise AttributeError(f"StatusLog has no field or column {name!r}") from None

    @property
    def pose(self) -> np.ndarray:
        """(N, 3): the columns x, y, phi side by side."""
        return np.column_stack([self.columns["x"], self.columns["y"], self.columns["phi"]])

    def __len__(self) -> int:
        return int(self.seq.size)

    @property
    def bridge_bits(self) -> np.ndarray:
        return (self.status >> BRIDGE_SHIFT) & 0xFFFF

    @property
    def controller_bits(self) -> np.ndarray:
        return self.status & 0xFFFF

    @property
    def control(self) -> np.ndarray:
        """Rows of a control step (diagnostics present): no zero-command bridge bit."""
        return (self.bridge_bits & BRIDGE_ZERO_COMMAND) == 0

    def final_counters(self) -> dict[str, int]:
        return {k: int(v[-1]) if v.size else 0 for k, v in self.counters.items()}


@dataclass
class CommandLog:
    """wheel_command_t messages."""

    log_utime: np.ndarray
    utime: np.ndarray
    seq: np.ndarray
    nwheels: np.ndarray
    wheel_speed: np.ndarray  #: (N, max nwheels), NaN-padded
    u: np.ndarray
    w: np.ndarray
    status: np.ndarray

    def __len__(self) -> int:
        return int(self.seq.size)


@dataclass
class BodyTrack:
    """One rigid body's samples (valid or not) in arrival order."""

    log_utime: np.ndarray
    utime: np.ndarray
    position: np.ndarray  #: (N, 3)
    yaw: np.ndarray
    valid: np.ndarray
    quaternion_norm: np.ndarray


@dataclass
class MocapLog:
    """Motion capture of one channel: the frames' utimes and each body's track."""

    channel: str
    frame_log_utime: np.ndarray  #: per frame (or per pose message)
    frame_utime: np.ndarray
    frame_seq: np.ndarray
    bodies: dict[str, BodyTrack]


@dataclass
class LcmLog:
    """Everything :func:`read_log` found in one log."""

    path: Path
    first_utime: int  #: logger time of the first event [us]
    events: int
    channels: dict[str, str]  #: channel -> type name ("?" for unknown)
    counts: dict[str, int]  #: channel -> events
    undecoded: dict[str, int]  #: channel -> packets that failed to decode
    roles: dict[str, str] = field(default_factory=dict)  #: role -> channel used
    status: StatusLog | None = None
    commands: CommandLog | None = None
    mocap: MocapLog | None = None
    truth: MocapLog | None = None
    obstacle_sets: list[Any] = field(default_factory=list)  #: decoded obstacle_set_t

    def log_time(self, log_utime: np.ndarray) -> np.ndarray:
        """Logger time [s] since the first event of the log."""
        return (np.asarray(log_utime, dtype=np.int64) - self.first_utime) * 1e-6


# ------------------------------------------------------------------------------- reading ---


def _fingerprints(types: Any) -> dict[bytes, tuple[str, Any]]:
    out: dict[bytes, tuple[str, Any]] = {}
    for name in ("controller_status_t", "wheel_command_t", "mocap_frame_t", "mocap_pose_t",
                 "obstacle_set_t", "reference_t", "obstacle_t"):
        cls = getattr(types, name, None)
        if cls is not None:
            out[bytes(cls._get_packed_fingerprint())] = (name, cls)
    return out


def _pad(rows: list[Any], width: int | None = None) -> np.ndarray:
    n = len(rows)
    m = width if width is not None else max((len(r) for r in rows), default=0)
    out = np.full((n, m), np.nan)
    for i, r in enumerate(rows):
        k = min(len(r), m)
        if k:
            out[i, :k] = np.asarray(r[:k], dtype=float)
    return out


def _status_log(msgs: list[tuple[int, Any]]) -> StatusLog:
    def col(name: str, dtype: Any = float) -> np.ndarray:
        return np.array([getattr(m, name) for _, m in msgs], dtype=dtype)

    def mat(name: str, width: int) -> np.ndarray:
        return _pad([list(getattr(m, name)) for _, m in msgs], width)

    scalar, per_obstacle = telemetry_columns()
    columns = {k: col(k) for k in scalar}
    columns.update({k: _pad([list(getattr(m, k)) for _, m in msgs]) for k in per_obstacle})
    return StatusLog(
        log_utime=np.array([ts for ts, _ in msgs], dtype=np.int64),
        utime=col("utime", np.int64),
        seq=col("seq", np.int64),
        columns=columns,
        p_d=mat("p_d", 2),
        v_d=mat("v_d", 2),
        nobstacles=col("nobstacles", np.int64),
        status=col("status", np.int64) & 0xFFFFFFFF,
        compute_us=col("compute_us", np.int64),
        latency_us=col("latency_us", np.int64),
        pose_age_us=col("pose_age_us", np.int64),
        counters={
            k: np.array([getattr(m, k, 0) for _, m in msgs], dtype=np.int64) for k in _COUNTERS
        },
    )


def _command_log(msgs: list[tuple[int, Any]]) -> CommandLog:
    return CommandLog(
        log_utime=np.array([ts for ts, _ in msgs], dtype=np.int64),
        utime=np.array([m.utime for _, m in msgs], dtype=np.int64),
        seq=np.array([m.seq for _, m in msgs], dtype=np.int64),
        nwheels=np.array([m.nwheels for _, m in msgs], dtype=np.int64),
        wheel_speed=_pad([list(m.wheel_speed) for _, m in msgs]),
        u=np.array([m.u for _, m in msgs], dtype=float),
        w=np.array([m.w for _, m in msgs], dtype=float),
        status=np.array([m.status for _, m in msgs], dtype=np.int64) & 0xFFFFFFFF,
    )


def _mocap_log(channel: str, msgs: list[tuple[int, Any]], kind: str) -> MocapLog:
    raw: dict[str, list[tuple[int, int, list[float], list[float], bool]]] = {}
    frame_ts: list[int] = []
    frame_utime: list[int] = []
    frame_seq: list[int] = []
    for ts, m in msgs:
        bodies = m.bodies if kind == "mocap_frame_t" else [m]
        fu = int(m.utime)
        frame_ts.append(ts)
        frame_utime.append(fu)
        frame_seq.append(int(m.seq))
        for b in bodies:
            u = int(b.utime) if int(b.utime) != 0 else fu
            raw.setdefault(str(b.body), []).append(
                (ts, u, list(b.position), list(b.orientation), bool(b.valid))
            )
    tracks: dict[str, BodyTrack] = {}
    for name, rows in raw.items():
        q = _pad([r[3] for r in rows], 4)
        tracks[name] = BodyTrack(
            log_utime=np.array([r[0] for r in rows], dtype=np.int64),
            utime=np.array([r[1] for r in rows], dtype=np.int64),
            position=_pad([r[2] for r in rows], 3),
            yaw=yaw_from_quaternion(q) if len(rows) else np.zeros(0),
            valid=np.array([r[4] for r in rows], dtype=bool),
            quaternion_norm=np.linalg.norm(q, axis=1) if len(rows) else np.zeros(0),
        )
    return MocapLog(channel, np.array(frame_ts, dtype=np.int64),
                    np.array(frame_utime, dtype=np.int64), np.array(frame_seq, dtype=np.int64),
                    tracks)


def _pick(role: str, candidates: dict[str, int], explicit: dict[str, str],
          exclude: set[str]) -> str | None:
    if role in explicit:
        return explicit[role] if explicit[role] in candidates else None
    default = DEFAULT_CHANNELS[role]
    if default in candidates and default not in exclude:
        return default
    if role == "truth":  # never guessed: the arena's own channel only
        return None
    left = {c: n for c, n in candidates.items() if c not in exclude}
    return max(left, key=lambda c: left[c]) if left else None


def read_log(path: PathLike, channels: dict[str, str] | None = None) -> LcmLog:
    """Decode an LCM log file (see the module docstring); ``channels`` maps roles (status,
    command, mocap, mocap_pose, truth) to channel names."""
    import lcm

    types = lcm_types()
    fps = _fingerprints(types)
    explicit = dict(channels or {})
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such log file")
    by_channel: dict[str, list[tuple[int, Any]]] = {}
    kinds: dict[str, Counter[str]] = {}
    counts: Counter[str] = Counter()
    undecoded: Counter[str] = Counter()
    first: int | None = None
    n = 0
    log = lcm.EventLog(str(p), "r")
    try:
        for ev in log:
            n += 1
            ts = int(ev.timestamp)
            first = ts if first is None else min(first, ts)
            ch = str(ev.channel)
            counts[ch] += 1
            data = bytes(ev.data)
            hit = fps.get(data[:8])
            if hit is None:
                undecoded[ch] += 1
                continue
            name, cls = hit
            try:
                msg = cls.decode(data)
            except Exception:  # noqa: BLE001 - a truncated packet with a valid fingerprint
                undecoded[ch] += 1
                continue
            kinds.setdefault(ch, Counter())[name] += 1
            by_channel.setdefault(ch, []).append((ts, msg))
    finally:
        log.close()

    channel_types = {
        ch: (kinds[ch].most_common(1)[0][0] if ch in kinds else "?") for ch in counts
    }
    out = LcmLog(path=p, first_utime=first or 0, events=n, channels=channel_types,
                 counts=dict(counts), undecoded=dict(undecoded))

    def of_type(type_name: str) -> dict[str, int]:
        return {ch: kinds[ch][type_name] for ch in kinds if kinds[ch][type_name]}

    def msgs(ch: str, type_name: str) -> list[tuple[int, Any]]:
        return [(ts, m) for ts, m in by_channel.get(ch, []) if type(m).__name__ == type_name]

    used: set[str] = set()
    for role in ("truth", "status", "command", "mocap", "mocap_pose"):
        picked = _pick(role, of_type(ROLE_TYPES[role]), explicit, used)
        if picked is None:
            continue
        used.add(picked)
        out.roles[role] = picked
        rows = msgs(picked, ROLE_TYPES[role])
        if role == "status":
            out.status = _status_log(rows)
        elif role == "command":
            out.commands = _command_log(rows)
        elif role == "truth":
            out.truth = _mocap_log(picked, rows, "mocap_frame_t")
        elif role == "mocap":
            out.mocap = _mocap_log(picked, rows, "mocap_frame_t")
        elif out.mocap is None:
            out.mocap = _mocap_log(picked, rows, "mocap_pose_t")
    for ch in of_type("obstacle_set_t"):
        out.obstacle_sets.extend(m for _, m in msgs(ch, "obstacle_set_t"))
    return out


# ----------------------------------------------------------------------------- analysis ---


def robot_body_name(mocap: MocapLog, robot: str | None = None) -> str | None:
    """The robot's body in a mocap log: ``robot`` if present, else "robot", else the body with
    the most samples (None when there is none)."""
    if robot is not None:
        return robot if robot in mocap.bodies else None
    if "robot" in mocap.bodies:
        return "robot"
    return max(mocap.bodies, key=lambda b: mocap.bodies[b].utime.size) if mocap.bodies else None


def robot_track(log: LcmLog, robot: str | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """(utime, (N, 3) poses, source) of the robot: the arena's truth, else the motion capture
    (valid, finite samples), else the poses the bridge used (source "status")."""
    for source, mc in (("truth", log.truth), ("mocap", log.mocap)):
        name = robot_body_name(mc, robot) if mc is not None else None
        if mc is None or name is None:
            continue
        tr = mc.bodies[name]
        ok = tr.valid & np.all(np.isfinite(tr.position), axis=1) & np.isfinite(tr.yaw)
        pose = np.column_stack([tr.position[ok, 0], tr.position[ok, 1], tr.yaw[ok]])
        return tr.utime[ok], pose, source
    if log.status is not None and len(log.status):
        c = log.status.control
        return log.status.utime[c], log.status.pose[c], "status"
    return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), "none"


def controller_time_of(log: LcmLog, utime: np.ndarray) -> np.ndarray | None:
    """Controller time [s] of utimes, from the telemetry's (utime, t) pairs (None without)."""
    s = log.status
    if s is None or not len(s):
        return None
    c = s.control
    if not np.any(c):
        return None
    offset = np.median(s.t[c] - s.utime[c] * 1e-6)
    return np.asarray(utime, dtype=np.int64) * 1e-6 + offset


def worst_margins(status: StatusLog) -> tuple[float | None, float | None]:
    """min over the control steps of 1 - |q| for e1 and e2 (metrics.band_margin)."""
    c = status.control
    out: list[float | None] = []
    for i in (1, 2):
        m = band_margin(getattr(status, f"e{i}")[c], getattr(status, f"e{i}_upper")[c],
                        getattr(status, f"e{i}_lower")[c])
        m = m[~np.isnan(m)]
        out.append(float(m.min()) if m.size and math.isfinite(float(m.min())) else None)
    return out[0], out[1]


def logged_latency_us(log: LcmLog) -> np.ndarray:
    """Pose -> command latency as seen by the logger [us]: the receive time of the first
    command carrying a frame's utime minus that of the frame (empty without both channels)."""
    if log.mocap is None or log.commands is None or not len(log.commands):
        return np.zeros(0)
    frame_ts: dict[int, int] = {}
    for u, ts in zip(log.mocap.frame_utime.tolist(), log.mocap.frame_log_utime.tolist()):
        frame_ts.setdefault(int(u), int(ts))
    # Bodies with their own utime (pose messages) also identify the pose.
    for tr in log.mocap.bodies.values():
        for u, ts in zip(tr.utime.tolist(), tr.log_utime.tolist()):
            frame_ts.setdefault(int(u), int(ts))
    seen: set[int] = set()
    out: list[float] = []
    bridge_zero = ((log.commands.status >> BRIDGE_SHIFT) & BRIDGE_ZERO_COMMAND) != 0
    for u, ts, z in zip(log.commands.utime.tolist(), log.commands.log_utime.tolist(),
                        bridge_zero.tolist()):
        if z or u in seen or u not in frame_ts:
            continue
        seen.add(u)
        out.append(float(ts - frame_ts[u]))
    return np.asarray(out, dtype=float)


@dataclass
class Replay:
    """The logged commands recomputed by a Python Controller on the logged poses."""

    seq: np.ndarray  #: seq of each replayed control step
    t: np.ndarray
    u: np.ndarray  #: recomputed (after the wheel mapping)
    w: np.ndarray
    wheel_speed: np.ndarray
    logged_u: np.ndarray  #: NaN where the log lacks the step's command
    logged_w: np.ndarray
    logged_wheel_speed: np.ndarray
    max_pose_diff: float  #: |pose from the mocap sample - pose the bridge reports|
    missing_commands: int = 0  #: steps whose command is not in the log (not compared)
    missing_poses: int = 0  #: steps whose pose is in neither the mocap nor the status log

    @property
    def max_abs_diff(self) -> float:
        """Largest |recomputed - logged| over u, w and the wheel speeds of the steps whose
        command is in the log (0 when none)."""
        ok = np.isfinite(self.logged_u)
        if not np.any(ok):
            return 0.0
        d = [np.abs(self.u[ok] - self.logged_u[ok]), np.abs(self.w[ok] - self.logged_w[ok]),
             np.abs(self.wheel_speed[ok] - self.logged_wheel_speed[ok]).reshape(-1)]
        return float(max(np.max(x) for x in d))


def _replay_index(log: LcmLog, robot: str | None
                  ) -> tuple[BodyTrack | None, dict[int, int], dict[int, int], dict[int, int]]:
    """The robot's mocap track and the rows of each utime (mocap) and seq (status, command)."""
    s, cm, mc = log.status, log.commands, log.mocap
    assert s is not None and cm is not None
    body: BodyTrack | None = None
    if mc is not None:
        name = robot_body_name(mc, robot)
        body = mc.bodies[name] if name is not None else None
    mocap_row: dict[int, int] = {}
    if body is not None:
        for i, (u, ok) in enumerate(zip(body.utime.tolist(), body.valid.tolist())):
            if ok:
                mocap_row.setdefault(int(u), i)
    status_row = {int(q): i for i, q in zip(np.flatnonzero(s.control).tolist(),
                                            s.seq[s.control].tolist())}
    cm_control = ((cm.status >> BRIDGE_SHIFT) & BRIDGE_ZERO_COMMAND) == 0
    cmd_row = {int(q): i for i, q in zip(np.flatnonzero(cm_control).tolist(),
                                         cm.seq[cm_control].tolist())}
    return body, mocap_row, status_row, cmd_row


def _replay_pose(s: StatusLog, body: BodyTrack | None, j: int | None,
                 si: int | None) -> tuple[np.ndarray | None, float]:
    """A step's pose: the mocap sample (row j) when logged, else the status's pose; and the
    largest difference between the two (0 when only one is there). None when neither is."""
    if j is not None and body is not None:
        pose = np.array([body.position[j, 0], body.position[j, 1], float(body.yaw[j])])
        if si is None:
            return pose, 0.0
        d = pose - s.pose[si]
        d[2] = math.remainder(float(d[2]), 2 * math.pi)
        return pose, float(np.max(np.abs(d)))
    if si is not None:
        return np.asarray(s.pose[si], dtype=float), 0.0
    return None, 0.0


def _wheel_command(wheels: Any, c: Any, nw: int) -> tuple[float, float, np.ndarray]:
    """(u, w, wheel speeds) the bridge publishes for command c (body command without wheels)."""
    if wheels is None:
        return c.u, c.w, np.zeros(nw)
    wc = wheels.command(c.u, c.w)
    return wc.u, wc.w, np.asarray(wc.speeds, dtype=float)[:nw]


def _logged_command(cm: CommandLog, ci: int | None, nw: int) -> tuple[float, float, np.ndarray]:
    """The logged (u, w, wheel speeds) of command row ci, NaN when the log lacks it."""
    if ci is None:
        return math.nan, math.nan, np.full(nw, np.nan)
    return float(cm.u[ci]), float(cm.w[ci]), cm.wheel_speed[ci, :nw]


def _check_replayable(scenario: Any) -> None:
    """ValueError for the bridge settings replay does not cover."""
    settings = scenario.extra.get("lcm", {}) if getattr(scenario, "extra", None) else {}
    if settings.get("tracked_obstacles") or settings.get("reference_source") == "stream" or (
            settings.get("restart") == "reset"):
        raise ValueError("replay covers fixed obstacles, the configured reference and "
                         "restart = \"resume\" only")


def _bridge_hold(scenario: Any) -> tuple[float, float]:
    """The bridge's hold interval at a start, 1 / rate_hz, and its cap, the watchdog timeout
    [s] (src/bridge_config.hpp defaults: rate_hz = 1 / dt, watchdog_timeout = 0.05)."""
    settings = scenario.extra.get("lcm", {}) if getattr(scenario, "extra", None) else {}
    rate_hz = float(settings.get("rate_hz", 1.0 / float(scenario.dt)))
    return 1.0 / rate_hz, float(settings.get("watchdog_timeout", 0.05))


def replay(log: LcmLog, scenario: Any, params: Any = None, robot: str | None = None) -> Replay:
    """Recompute every control step of the bridge with ``safetrack.Controller`` from the
    logged motion capture, following the bridge's step (bridge_core.hpp): reset at the first
    step (t = scenario.t0), then ``advance(t - t_prev)`` -- skipped after a zero-command step
    -- ``set_hold_interval`` (the last measured interval; 1 / rate_hz at the first step) and
    ``evaluate(t, pose, reference(t), obstacles at t)``, t = t0 + (utime - utime0) 1e-6,
    yaw from the quaternion by the bridge's formula, then the wheels' ``command(u, w)``.

    The steps are the control commands and control status messages of the log (by seq: a step
    stays in the sequence when the logger missed one of its two messages); the pose is the
    mocap sample with the step's utime, else the status's pose (the same doubles). Covers the
    configured reference and fixed obstacles with restart = "resume" (tracked or streamed
    obstacles and a streamed reference are not replayed: ValueError).
    """
    from .._core import Controller
    from .._core import status as core_status

    _check_replayable(scenario)
    s, cm = log.status, log.commands
    if s is None or cm is None:
        raise ValueError("replay needs the status and command channels")
    body, mocap_row, status_row, cmd_row = _replay_index(log, robot)
    seqs = sorted(set(status_row) | set(cmd_row))
    nw = int(cm.nwheels[next(iter(cmd_row.values()))]) if cmd_row else 0
    ctl = Controller(params if params is not None else scenario.params)
    start_hold, watchdog = _bridge_hold(scenario)
    hold = start_hold
    wheels = scenario.wheels
    out_seq: list[int] = []
    out_t: list[float] = []
    out_u: list[float] = []
    out_w: list[float] = []
    out_speeds: list[np.ndarray] = []
    lu: list[float] = []
    lw: list[float] = []
    ls: list[np.ndarray] = []
    pose_diff = 0.0
    missing_poses = 0
    utime0: int | None = None
    t_last = 0.0
    pending = False
    for q in seqs:
        si, ci = status_row.get(q), cmd_row.get(q)
        utime = int(s.utime[si]) if si is not None else int(cm.utime[ci])
        pose, diff = _replay_pose(s, body, mocap_row.get(utime), si)
        if pose is None:
            missing_poses += 1  # the step cannot be recomputed: the sequence is broken here
            continue
        pose_diff = max(pose_diff, diff)
        if utime0 is None:
            utime0 = utime
        t = float(scenario.t0) + (utime - utime0) * 1e-6
        p_d, v_d = scenario.reference.sample(t)
        obstacles = [o.at(t) for o in scenario.obstacles]
        if len(out_seq) == 0:
            ctl.reset(t, pose, p_d, v_d, obstacles)
            hold = start_hold  # the bridge's hold interval before one is measured
        elif pending and t > t_last:
            ctl.advance(t - t_last)
        if len(out_seq) > 0 and t > t_last:
            hold = min(t - t_last, watchdog)  # the last measured interval, as the bridge
        ctl.set_hold_interval(hold)
        c = ctl.evaluate(t, pose, p_d, v_d, obstacles)
        pending = (int(c.status) & int(core_status.zero_command)) == 0
        t_last = t
        u_, w_, sp = _wheel_command(wheels, c, nw)
        for col, v in zip((out_seq, out_t, out_u, out_w, out_speeds), (q, t, u_, w_, sp)):
            col.append(v)
        for col, v in zip((lu, lw, ls), _logged_command(cm, ci, nw)):
            col.append(v)
    n = len(out_seq)
    return Replay(
        seq=np.asarray(out_seq, dtype=np.int64), t=np.asarray(out_t), u=np.asarray(out_u),
        w=np.asarray(out_w), wheel_speed=np.asarray(out_speeds).reshape(n, nw),
        logged_u=np.asarray(lu), logged_w=np.asarray(lw),
        logged_wheel_speed=np.asarray(ls).reshape(n, nw), max_pose_diff=pose_diff,
        missing_commands=int(np.count_nonzero(np.isnan(np.asarray(lu)))),
        missing_poses=missing_poses,
    )


def seq_gaps(seq: np.ndarray) -> int:
    """Messages missing from a log by their seq (+1 per message): max - min + 1 - unique."""
    u = np.unique(np.asarray(seq, dtype=np.int64))
    return int(u[-1] - u[0] + 1 - u.size) if u.size else 0


def nonfinite_commands(commands: CommandLog) -> int:
    """Commands with a non-finite u, w or wheel speed (of its nwheels)."""
    bad = ~np.isfinite(commands.u) | ~np.isfinite(commands.w)
    for i, n in enumerate(commands.nwheels.tolist()):
        if not np.all(np.isfinite(commands.wheel_speed[i, : max(int(n), 0)])):
            bad[i] = True
    return int(np.count_nonzero(bad))


def status_bit_counts(status: StatusLog) -> dict[str, int]:
    """How many telemetry rows carry each controller and bridge bit (non-zero counts only)."""
    from .._core import status as core_status

    out: dict[str, int] = {}
    for bit in range(16):
        k = int(np.count_nonzero(status.controller_bits & (1 << bit)))
        if k:
            out[core_status.bit_name(1 << bit)] = k
    for name, b in BRIDGE_BITS.items():
        k = int(np.count_nonzero(status.bridge_bits & b))
        if k:
            out[f"bridge.{name}"] = k
    return out


def _stats(a: np.ndarray) -> dict[str, float | None]:

    return latency_summary(a)


def log_summary(log: LcmLog) -> dict[str, Any]:
    """Counts, margins, min h, latencies and status bits of a log (JSON-serialisable)."""
    out: dict[str, Any] = {
        "log": str(log.path),
        "events": log.events,
        "channels": {ch: {"type": log.channels[ch], "events": log.counts[ch],
                          "undecoded": log.undecoded.get(ch, 0)} for ch in sorted(log.counts)},
        "roles": dict(log.roles),
    }
    s = log.status
    if s is not None and len(s):
        c = s.control
        e1m, e2m = worst_margins(s)
        h = s.h[c] if s.h.size else np.zeros((0, 0))
        min_h = [float(np.nanmin(h[:, k])) if np.any(np.isfinite(h[:, k])) else None
                 for k in range(h.shape[1])] if h.ndim == 2 else []
        lat = s.latency_us[s.latency_us >= 0]
        out.update({
            "status_messages": len(s),
            "control_steps": int(np.count_nonzero(c)),
            "t_start": float(s.t[c][0]) if np.any(c) else None,
            "t_end": float(s.t[c][-1]) if np.any(c) else None,
            "worst_margin_e1": e1m,
            "worst_margin_e2": e2m,
            "min_h": min_h,
            "min_distance": [float(np.nanmin(s.distance[c][:, k]))
                             if np.any(np.isfinite(s.distance[c][:, k])) else None
                             for k in range(s.distance.shape[1])] if np.any(c) else [],
            "max_abs_u": float(np.max(np.abs(s.u[c]))) if np.any(c) else None,
            "max_abs_w": float(np.max(np.abs(s.w[c]))) if np.any(c) else None,
            "bridge_latency_us": _stats(lat.astype(float)),
            "compute_us": _stats(s.compute_us[c].astype(float)),
            "counters": s.final_counters(),
            "status_bits": status_bit_counts(s),
        })
    if s is not None and len(s):
        out["status_missing"] = seq_gaps(s.seq)
    if log.commands is not None:
        out["commands"] = len(log.commands)
        out["commands_missing"] = seq_gaps(log.commands.seq)
        out["nonfinite_commands"] = nonfinite_commands(log.commands)
    if log.mocap is not None:
        out["mocap_frames"] = int(log.mocap.frame_utime.size)
        out["mocap_bodies"] = sorted(log.mocap.bodies)
    lat = logged_latency_us(log)
    if lat.size:
        out["logged_latency_us"] = _stats(lat)
    return out
