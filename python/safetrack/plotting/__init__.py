"""Figures (matplotlib, Agg backend: no display needed).

:mod:`.simulation` draws simulation results: one run (``safetrack simulate --plots``) and the
paper's Figs. 1-5 for the compared methods (``safetrack reproduce``); :mod:`.log` draws an LCM log
of a bridge run (``safetrack plot-log``, ``safetrack hil``). Importing this package imports no
matplotlib; the submodules do.
"""
