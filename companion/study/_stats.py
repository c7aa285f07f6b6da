"""The study's statistics (pure): means with 95 % confidence intervals and the paired tests.

* Mean of an index per method: Student-t interval ``mean +- t_{0.975, n-1} s / sqrt(n)``.
* Paired difference (switching minus distance) of each index, per run: its mean and t interval, the paired
  t-test (``scipy.stats.ttest_rel``) and the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided,
  zero differences dropped, as Wilcoxon's original rule; normal approximation with continuity correction when
  there are ties or many runs, which is scipy's automatic choice). With every difference zero there is nothing
  to test: both p-values are reported as 1.0, with a note.
* Share of runs above 60 % rho_vis^UAV per method, with a Wilson score interval.
* Switching branch counts: how many of the switching method's plans were solved with each cost.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from companion.study._mission import METHODS
from companion.study._runs import KINDS

__all__ = ["summarise"]

INDICES: tuple[str, ...] = ("rho_uav", "rho_target")
THRESHOLD = 0.6


def _mean_ci(x: NDArray[np.float64]) -> dict[str, float]:
    from scipy import stats

    n = len(x)
    mean = float(np.mean(x)) if n else math.nan
    if n < 2:
        return {"mean": mean, "ci95_lo": math.nan, "ci95_hi": math.nan, "sd": math.nan}
    sd = float(np.std(x, ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"mean": mean, "ci95_lo": mean - half, "ci95_hi": mean + half, "sd": sd}


def _wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _paired(a: NDArray[np.float64], b: NDArray[np.float64]) -> dict[str, Any]:
    from scipy import stats

    d = b - a
    out: dict[str, Any] = {"difference": _mean_ci(d), "n_nonzero": int(np.count_nonzero(d))}
    if np.count_nonzero(d) == 0:
        out.update(t_p=1.0, wilcoxon_p=1.0, note="every paired difference is zero: the methods flew identically")
        return out
    if len(d) < 2:
        out.update(t_p=math.nan, wilcoxon_p=math.nan, note="fewer than 2 runs")
        return out
    out["t_p"] = float(stats.ttest_rel(b, a).pvalue)
    out["wilcoxon_p"] = float(stats.wilcoxon(b, a, zero_method="wilcox", alternative="two-sided").pvalue)
    out["note"] = ""
    return out


def summarise(columns: dict[str, NDArray[np.float64]]) -> dict[str, Any]:
    """Everything the summary reports, from ``runs.csv``'s columns (name -> per-run values)."""
    n = len(columns["run"])
    out: dict[str, Any] = {"runs": n, "methods": {}, "paired": {}, "branches": {}}
    for m in METHODS:
        rho = columns[f"{m}_rho_uav"]
        above = int(np.count_nonzero(rho > THRESHOLD))
        lo, hi = _wilson(above, n)
        out["methods"][m] = {
            **{idx: _mean_ci(columns[f"{m}_{idx}"]) for idx in INDICES},
            "share_rho_uav_above_60pct": {
                "share": above / n if n else math.nan,
                "runs": above,
                "ci95_lo": lo,
                "ci95_hi": hi,
            },
            "plans": int(columns[f"{m}_plans"].sum()),
            "failed_plans": int(columns[f"{m}_failed"].sum()),
            "circle_err_m": _mean_ci(columns[f"{m}_circle_err_m"]),
        }
    for idx in INDICES:
        out["paired"][idx] = _paired(columns[f"distance_{idx}"], columns[f"switching_{idx}"])
    total = sum(int(columns[f"switching_n_{k}"].sum()) for k in KINDS)
    for k in KINDS:
        c = int(columns[f"switching_n_{k}"].sum())
        out["branches"][k] = {
            "plans": c,
            "share": c / total if total else math.nan,
            "runs_with_it": int(np.count_nonzero(columns[f"switching_n_{k}"])),
        }
    return out
