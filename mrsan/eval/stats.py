"""Statistics over training seeds: mean and 95 % Student-t confidence interval (no SciPy).

CIs over *test cases* (bootstrap) live in :mod:`mrsan.eval.metrics`; this module owns the
CI over *seeds* used by the tables (``mrsan table``, ``mrsan table1``) and the learning-curve
bands (:mod:`mrsan.eval.curves`), and the CI of the difference of two rows' means over seeds.
"""

from __future__ import annotations

import math
from typing import Iterable

# two-sided 97.5 % Student t quantiles for 1..30 degrees of freedom
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def t975(dof: int) -> float:
    """The 97.5 % quantile of Student's t with ``dof`` degrees of freedom (1.96 beyond 30)."""
    if dof < 1:
        raise ValueError(f"dof={dof} must be >= 1")
    return _T975[dof - 1] if dof <= len(_T975) else 1.96


def seed_mean_ci(values: Iterable[float]) -> dict[str, float | int | None]:
    """{mean, ci_low, ci_high, half_width, n} over seeds; one seed has no CI (None)."""
    xs = [float(v) for v in values]
    n = len(xs)
    if n == 0:
        raise ValueError("seed_mean_ci needs at least one value")
    mean = sum(xs) / n
    if n == 1:
        return {"mean": mean, "ci_low": None, "ci_high": None, "half_width": None, "n": 1}
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    half = t975(n - 1) * sd / math.sqrt(n)
    return {"mean": mean, "ci_low": mean - half, "ci_high": mean + half, "half_width": half, "n": n}


def mean_diff_ci(a: Iterable[float], b: Iterable[float], fixed_a: bool = False,
                 fixed_b: bool = False) -> dict[str, float | int | str] | None:
    """Mean(b) − mean(a) over seeds with its 95 % CI; None when neither side has two values.

    * Both sides with two or more seeds (``"test": "welch"``): Welch's CI, the
      Welch–Satterthwaite degrees of freedom rounded down (a wider, conservative CI;
      ``n_a + n_b − 2`` when neither side varies).
    * One side with a single value marked fixed (``fixed_a``/``fixed_b``: a deterministic
      baseline such as ORCA on a fixed suite; ``"test": "fixed"``): the Student-t CI of the
      other side's mean, shifted by that value.
    * One side with a single value not marked fixed (one training seed: itself one draw;
      ``"test": "one seed"``): that draw is given the other side's spread over seeds, so the
      standard error is s·√(1/n + 1) with n − 1 degrees of freedom.

    ``"spread"`` is False when the standard error is 0 (no side varies): the CI is then a
    point, and says nothing about separation."""
    xa, xb = [float(v) for v in a], [float(v) for v in b]
    na, nb = len(xa), len(xb)
    if na == 0 or nb == 0 or (na < 2 and nb < 2):
        return None
    ma, mb = sum(xa) / na, sum(xb) / nb
    sa2 = sum((x - ma) ** 2 for x in xa) / (na - 1) if na > 1 else 0.0  # per-seed variances
    sb2 = sum((x - mb) ** 2 for x in xb) / (nb - 1) if nb > 1 else 0.0
    if na > 1 and nb > 1:
        va, vb = sa2 / na, sb2 / nb
        se2 = va + vb
        test = "welch"
        # + 1e-9: a whole-number dof computed a hair below itself must not lose a degree
        dof = int(se2 ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1)) + 1e-9) if se2 > 0 else na + nb - 2
    else:
        single_fixed, n, s2 = (fixed_a, nb, sb2) if na == 1 else (fixed_b, na, sa2)
        test = "fixed" if single_fixed else "one seed"
        se2 = s2 / n + (0.0 if single_fixed else s2)
        dof = n - 1
    dof = max(1, dof)
    half = t975(dof) * math.sqrt(se2)
    diff = mb - ma
    return {"diff": diff, "ci_low": diff - half, "ci_high": diff + half, "dof": dof, "n_a": na, "n_b": nb,
            "test": test, "spread": se2 > 0}
