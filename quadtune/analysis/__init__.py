"""The analysis of flown flights: what ``analyze`` measures in a loaded PX4 ULog.

:mod:`~quadtune.analysis.flight` (one flight against PX4's setpoints or a config's curve) and
its result types (:mod:`~quadtune.analysis.result`); :mod:`~quadtune.analysis.tracked` (the
tracked part and its stretches) and :mod:`~quadtune.analysis.flown` (the tracking interval,
steady and transient parts, laps, the guarantee); :mod:`~quadtune.analysis.compare` (two
flights' headline metrics and deltas) and :mod:`~quadtune.analysis.table` (the many-log
table's rows). Nothing here prints, plots or reads more than one log.
"""
