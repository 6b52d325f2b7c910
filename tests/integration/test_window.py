"""One ``--window`` selects the same samples in ``trim`` and ``analyze`` (a real PX4 log).

Both compare in whole microseconds (:func:`quadtune.ulog.segments.in_window`), as the log
stamps its samples. Bounds 0.4 us past a sample on each side round back onto that sample, so a
comparison in float seconds would drop both end samples while the microsecond one keeps them.
"""

from __future__ import annotations

import numpy as np
from helpers.samples import V116

from quadtune.analysis.flight import analyze_flight
from quadtune.analysis.result import AnalyzeOptions
from quadtune.commands.trim import TrimOptions, run_trim
from quadtune.ulog.reader import load_flight


def test_trim_and_analyze_select_the_same_attitude_samples(ulog_samples) -> None:
    path = ulog_samples / V116
    log = load_flight(path)
    t = log.q_att.t_s
    inside = t[(t > 25.0) & (t < 45.0)]  # the long offboard hover (20.4-52.0 s)
    x0, x1 = float(inside[0]), float(inside[-1])
    window = (x0 + 4e-7, x1 - 4e-7)
    trimmed = run_trim(path, options=TrimOptions(method="B", window_s=window))
    analysed = analyze_flight(log, AnalyzeOptions(window_s=window))
    assert analysed.att is not None
    kept = analysed.att.t_s[analysed.att.kept]
    assert trimmed.att_t_s[0] == x0 and trimmed.att_t_s[-1] == x1
    np.testing.assert_array_equal(trimmed.att_t_s, kept)
    assert analysed.hover[0].n_samples == kept.size
