"""Campaigns: validate a controller preset on many random scenarios (``safetrack campaign``).

- :mod:`.families`: the TOML family files (``safetrack/data/families``) and the sampler of one
  run, seeded from (campaign seed, family, index);
- :mod:`.metrics`: the per-run metrics recomputed from the time series, Wilson intervals;
- :mod:`.runner`: one run as a task, the ``local`` (process pool) and ``dask`` engines;
- :mod:`.campaign`: a whole campaign with its outputs (runs.parquet, summary.json, SUMMARY.md,
  figures), resuming and reruns.

Definitions and the family schema: docs/campaigns.md.
"""

from __future__ import annotations

from .campaign import CampaignConfig, CampaignResult, parse_sweep, rerun, run_campaign
from .families import Family, FamilyError, RunSpec, list_families, load_families, sample_run
from .metrics import FAILURE_KINDS, run_metrics, wilson
from .runner import DEFAULT_PRESET, CampaignError, RunTask, execute

__all__ = [
    "DEFAULT_PRESET", "FAILURE_KINDS", "CampaignConfig", "CampaignError", "CampaignResult",
    "Family", "FamilyError", "RunSpec", "RunTask", "execute", "list_families", "load_families",
    "parse_sweep", "rerun", "run_campaign", "run_metrics", "sample_run", "wilson",
]
