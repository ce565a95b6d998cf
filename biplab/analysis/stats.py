"""Across-run statistics: the mean and a 95 % confidence band (Student t) per plotted point."""

from __future__ import annotations

import math

# Two-sided 95 % Student t critical values t(0.975, df) for df = 1..30; beyond 30 the normal 1.96 is within 2 %.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t975(df: int) -> float:
    """The two-sided 95 % Student t critical value for df degrees of freedom (NaN for df < 1)."""
    if df < 1:
        return math.nan
    return _T975[df - 1] if df <= len(_T975) else 1.96


def mean_band(frame, keys: list[str], value: str = "value"):
    """Per keys: n runs, mean, and the 95 % band mean +- t * s / sqrt(n) (lo = hi = mean when n == 1)."""
    g = frame.groupby(keys, sort=False, dropna=False)[value]
    out = g.agg(["count", "mean", "std"]).reset_index().rename(columns={"count": "n"})
    half = [t975(int(n) - 1) * s / math.sqrt(n) if n > 1 else 0.0 for n, s in zip(out["n"], out["std"])]
    out["lo"] = out["mean"] - half
    out["hi"] = out["mean"] + half
    return out.drop(columns=["std"])
