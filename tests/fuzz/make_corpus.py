"""Write the seed corpus of the libFuzzer harnesses (tests/fuzz/corpus/<harness>/).

Run from the repository root with the package installed (it uses safetrack.lcmtypes):
``.venv/bin/python tests/fuzz/make_corpus.py``. The seeds are small and committed; the fuzzers
grow their working corpus elsewhere (build/sanitize/corpus).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

from safetrack.lcmtypes import (
    mocap_frame_t,
    mocap_pose_t,
    obstacle_set_t,
    obstacle_t,
    reference_t,
)

ROOT = Path(__file__).resolve().parent / "corpus"
T0 = 1_700_000_000_000_000


def pose(name: str, utime: int, seq: int, x: float, y: float, phi: float) -> mocap_pose_t:
    b = mocap_pose_t()
    b.utime, b.seq, b.body = utime, seq, name
    b.position = [x, y, 0.0]
    b.orientation = [math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)]
    b.valid = True
    return b


def frame(utime: int, seq: int) -> bytes:
    f = mocap_frame_t()
    f.utime, f.seq = utime, seq
    f.bodies = [pose("robot", utime, seq, 0.0, -0.5, math.pi / 2),
                pose("walker", utime, seq, 1.0, 0.5, 0.0)]
    f.nbodies = len(f.bodies)
    return bytes(f.encode())


def obstacle_set(utime: int) -> bytes:
    s = obstacle_set_t()
    s.utime = utime
    o = obstacle_t()
    o.name = "box"
    o.position, o.velocity = [2.0, 0.0], [-0.1, 0.0]
    o.radius, o.margin, o.beta = 0.2, 0.1, 0.01
    s.obstacles = [o]
    s.nobstacles = 1
    return bytes(s.encode())


def reference(utime: int) -> bytes:
    r = reference_t()
    r.utime = utime
    r.position, r.velocity = [0.4, -0.2], [0.0, 0.08]
    return bytes(r.encode())


def write(harness: str, name: str, data: bytes) -> None:
    d = ROOT / harness
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.bin").write_bytes(data)


def small(v: float) -> bytes:
    """fuzz::Bytes::f64's "sane" encoding: mode < 160, then int16 / 8192."""
    return bytes([0]) + struct.pack(">h", max(-32768, min(32767, int(round(v * 8192)))))


def main() -> None:
    # fuzz_wire: byte 0 = type (0 frame, 1 pose, 2 obstacle set, 3 reference), then the packet.
    write("fuzz_wire", "frame", bytes([0]) + frame(T0, 1))
    write("fuzz_wire", "pose", bytes([1]) + bytes(pose("robot", T0, 1, 0.0, -0.5, 1.0).encode()))
    write("fuzz_wire", "obstacles", bytes([2]) + obstacle_set(T0))
    write("fuzz_wire", "reference", bytes([3]) + reference(T0))
    write("fuzz_wire", "truncated_frame", bytes([0]) + frame(T0, 1)[:-5])

    # fuzz_core: events (op, clock step in 256 us, payload); op 4 = a generated robot frame,
    # 5 = obstacle set, 6 = reference, 7 = timers, 0-3 = raw packets of length 4 x byte.
    def raw(op: int, data: bytes) -> bytes:
        data = data + bytes(-len(data) % 4)
        return bytes([op, 39, len(data) // 4]) + data

    gen = bytearray()
    for k in range(40):
        gen += bytes([6, 39, 0]) + small(0.0) + small(0.0) + small(0.0) + small(0.08)
        gen += bytes([4, 39, 0]) + small(0.0) + small(0.0) + small(0.0) + small(0.5) \
            + small(1.0) + small(0.0)
        if k % 10 == 0:
            gen += bytes([7, 20])
    write("fuzz_core", "generated", bytes(gen))
    stream = bytearray()
    for k in range(20):
        stream += raw(3, reference(T0 + 10_000 * k))
        stream += raw(0, frame(T0 + 10_000 * k, k + 1))
    stream += raw(2, obstacle_set(T0 + 200_000)) + bytes([7, 200])
    write("fuzz_core", "packets", bytes(stream))

    # fuzz_controller: method, obstacle count, obstacles, pose, reference, then steps.
    ctl = bytearray([0, 1])
    ctl += small(0.5) + small(1.2) + small(0.0) + small(0.0) + small(0.2) + small(0.1) + small(0.1)
    ctl += small(0.0) + small(0.0) + small(0.0) + small(0.0) + small(0.0) + small(0.0) + small(0.0)
    for _ in range(50):
        ctl += bytes([0]) + small(0.1) + small(0.1) + small(0.1)
    write("fuzz_controller", "nominal", bytes(ctl))
    write("fuzz_controller", "extremes", bytes([1, 3]) + bytes([255] * 200))


if __name__ == "__main__":
    main()
