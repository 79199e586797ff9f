"""Small statistics shared by stages that may not import the report (it is downstream)."""

from __future__ import annotations

import numpy as np


def mean_ci95(values, *, random_state, method: str, resamples: int) -> list[float] | None:
    """The 95 % bootstrap interval (scipy.stats.bootstrap) of the mean of ``values``; None
    below two values, the value itself twice when they are all equal. ``random_state`` as
    scipy takes it (an int seeds a legacy RandomState, a Generator is used as is)."""
    from scipy import stats

    data = np.asarray(values, dtype=float)
    if len(data) < 2:
        return None
    if np.ptp(data) == 0.0:
        return [float(data[0])] * 2
    result = stats.bootstrap(
        (data,),
        np.mean,
        confidence_level=0.95,
        n_resamples=resamples,
        method=method,
        random_state=random_state,
    )
    return [float(result.confidence_interval.low), float(result.confidence_interval.high)]
