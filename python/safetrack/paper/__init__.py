"""The paper's section A reproduced and measured (``safetrack reproduce``).

:mod:`.reproduce` runs every (preset, time model, method), measures the runs and writes
``metrics.json``, the CSVs, the figures and ``sensitivity.json``; :mod:`.report` renders
``REPORT.md`` from those numbers.
"""
