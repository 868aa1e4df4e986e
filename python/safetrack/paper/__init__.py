"""The paper's section A reproduced and measured (``safetrack reproduce``).

:mod:`.reproduce` runs every (preset, time model, method) and writes ``metrics.json``, the CSVs,
the figures and ``sensitivity.json``; :mod:`.runs` is one run and its measurement, :mod:`.studies`
the sensitivity, ablations, dt scan and findings, :mod:`.progress` the progress bar;
:mod:`.report` renders ``REPORT.md`` from those numbers.
"""
