"""JSON output shared by the command line, the reproduction and the lab tools.

:func:`params_to_json` writes every ``ControllerParams`` field as plain JSON (enums by name,
structs as dicts, inf as ``"inf"``); :func:`write_json` writes any nested dict/list of numbers,
numpy scalars and paths with NaN and inf as null.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["params_to_json", "plain", "to_json_value", "write_json"]


def to_json_value(value: Any) -> Any:
    """Plain JSON for a parameter value: enums by name, structs as dicts, inf as "inf"."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isnan(f):
            return None
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        return [to_json_value(v) for v in value]
    name = getattr(value, "name", None)
    if isinstance(name, str) and hasattr(type(value), "__members__"):
        return name  # pybind11 or Python enum
    fields = _public_fields(value)
    if fields:
        return {k: to_json_value(getattr(value, k)) for k in fields}
    return str(value)


def _public_fields(obj: Any) -> list[str]:
    names = []
    for k in dir(obj):
        if k.startswith("_"):
            continue
        try:
            v = getattr(obj, k)
        except Exception:  # noqa: BLE001, S112 - a property that cannot be read is skipped
            continue
        if not callable(v):
            names.append(k)
    return names


def params_to_json(params: Any) -> dict[str, Any]:
    """Every ControllerParams field as plain JSON."""
    return {k: to_json_value(getattr(params, k)) for k in _public_fields(params)}


def write_json(path: Path | str, data: Any) -> Path:
    """Write data as indented JSON (NaN/inf as null); creates the parent directory."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(plain(data), indent=2) + "\n", encoding="utf-8")
    return out


def plain(value: Any) -> Any:
    """value with NaN and inf as None, numpy scalars as Python ones, paths as strings (recursively
    through dicts, lists and tuples), so that ``json.dumps(..., allow_nan=False)`` works."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
