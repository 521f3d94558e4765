"""Does a result carry over to test cases no table evaluates? (issue 28: held-out cases)

The held-out suite (:func:`held_out_suite`) is the test slot's cases from
:data:`HELD_OUT_OFFSET` = 500 on: same scenario, same seed range, never in a table (they
evaluate cases 0 … 499). It lives here, not in :mod:`mrsan.eval.suites`, so that the cached
test-suite evaluations (whose code version hashes that module) stay valid; ``mrsan heldout``
adds this file's hash to its own cache key. :func:`compare` sets a policy's success on
the 500-case test suite against its success on held-out cases: both rates with their bootstrap
CIs over cases (``mrsan eval``'s), and the difference held-out − test with its 95 % CI
(:func:`proportion_diff_ci`: two independent binomial samples, normal approximation). The
verdict is *agrees* when that CI holds 0, *differs* otherwise.
"""

from __future__ import annotations

import math
from typing import Any

from mrsan.env.config import EnvConfig
from mrsan.env.seeds import SUITE_SPAN
from mrsan.eval.suites import DEFAULT_EPISODES, Suite, test_suite

Z975 = 1.959964
#: the first held-out case within the test slot: every table evaluates the cases below it
HELD_OUT_OFFSET = DEFAULT_EPISODES


def held_out_suite(cfg: EnvConfig, episodes: int = DEFAULT_EPISODES) -> Suite:
    """``episodes`` test cases of ``cfg``'s slot from :data:`HELD_OUT_OFFSET` on (kind ``held-out``)."""
    if not 1 <= int(episodes) <= SUITE_SPAN - HELD_OUT_OFFSET:
        raise ValueError(f"episodes={episodes} is not allowed; the held-out suite holds 1 to "
                         f"{SUITE_SPAN - HELD_OUT_OFFSET} cases")
    seeds = test_suite(cfg, HELD_OUT_OFFSET + int(episodes)).seeds[HELD_OUT_OFFSET:]
    base = test_suite(cfg, 1)
    return Suite(base.name, "held-out", base.index, seeds)


def proportion_diff_ci(p_a: float, n_a: int, p_b: float, n_b: int) -> dict[str, float]:
    """``p_b − p_a`` (fractions of ``n_b`` / ``n_a`` independent cases) with its 95 % CI (Wald)."""
    for p, n in ((p_a, n_a), (p_b, n_b)):
        if n < 1 or not 0.0 <= p <= 1.0:
            raise ValueError(f"a rate of {p!r} over {n!r} cases is not a proportion (0..1 over >= 1 case)")
    diff = p_b - p_a
    half = Z975 * math.sqrt(p_a * (1 - p_a) / n_a + p_b * (1 - p_b) / n_b)
    return {"diff": diff, "ci_low": diff - half, "ci_high": diff + half}


def compare(test: dict[str, Any], held_out: dict[str, Any]) -> dict[str, Any]:
    """One row from the two evaluations' ``summary.json`` (success rate, in %)."""
    rows = {}
    for name, summary in (("test", test), ("held_out", held_out)):
        m = summary["metrics"]["success_rate"]
        rows[name] = {"success": 100 * m["value"], "ci_low": 100 * m["ci_low"], "ci_high": 100 * m["ci_high"],
                      "episodes": int(summary["episodes"])}
    d = proportion_diff_ci(rows["test"]["success"] / 100, rows["test"]["episodes"],
                           rows["held_out"]["success"] / 100, rows["held_out"]["episodes"])
    rows["diff"] = {k: 100 * v for k, v in d.items()}
    rows["verdict"] = "agrees" if d["ci_low"] <= 0.0 <= d["ci_high"] else "differs"
    return rows


def heldout_markdown(rows: list[dict[str, Any]]) -> str:
    """The comparison table: one line per evaluated policy."""
    lines = ["# Held-out test cases against the 500-case test suite", "",
             "Success in % [95 % bootstrap CI over cases]; held-out: the test slot's cases from 500 on, which no "
             "table evaluates (`mrsan heldout`). Difference: held-out − test, 95 % CI of two independent "
             "proportions (normal approximation); *agrees*: the CI holds 0.", "",
             "| Method | Config | Seed | Test | Held-out | Difference (points) | Verdict |", "|---" * 7 + "|"]
    for r in rows:
        t, h, d = r["test"], r["held_out"], r["diff"]
        seed = "—" if r.get("seed") is None else str(r["seed"])
        lines.append(f"| {r['label']} | {r['config']} | {seed} | {t['success']:.1f} [{t['ci_low']:.1f}, "
                     f"{t['ci_high']:.1f}] ({t['episodes']}) | {h['success']:.1f} [{h['ci_low']:.1f}, "
                     f"{h['ci_high']:.1f}] ({h['episodes']}) | {d['diff']:+.1f} [{d['ci_low']:+.1f}, "
                     f"{d['ci_high']:+.1f}] | {r['verdict']} |")
    agree = sum(r["verdict"] == "agrees" for r in rows)
    lines += ["", f"{agree} of {len(rows)} agree within the CI. At 95 % each, about 1 in 20 differs by chance."]
    return "\n".join(lines) + "\n"
