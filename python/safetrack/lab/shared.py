"""What the arena, hil and the log reader share: the LCM message types and latency statistics."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["latency_summary", "lcm_types"]


def lcm_types() -> Any:
    """The module ``safetrack.lcmtypes`` (the lcm-gen'd Python classes, built with the
    package); ImportError with a hint when the package was built without the bridge."""
    try:
        from .. import lcmtypes
    except ImportError as exc:  # pragma: no cover - depends on the build
        raise ImportError(
            "safetrack.lcmtypes is missing: the package was built without the LCM bridge "
            "(SAFETRACK_BUILD_BRIDGE=OFF or lcm not installed at build time)"
        ) from exc
    return lcmtypes


def latency_summary(samples_us: Any) -> dict[str, float | None]:
    """median, p99, max, mean and n of a latency sample [us] (None when empty)."""
    a = np.asarray(samples_us, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"median": None, "p99": None, "max": None, "mean": None, "n": 0}
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "n": int(a.size),
    }
