"""Social score F̂_SC (reconstruction, SPEC §7) on hand-made episode sets, and the summary."""

import math

import numpy as np
import pandas as pd
import pytest

from mrsan.eval.metrics import SOCIAL_LABEL, social_score, social_terms, episode_arrays, summarize
from mrsan.eval.runner import columns

T_MAX = 50.0
D_U = 0.45


def sigma(x):
    return 1.0 / (1.0 + math.exp(-x))


def episodes(outcomes, robots):
    """robots[i] = list over episodes of (reach_time or None, t_min, disc_steps, disc_sum)."""
    n_rob = len(robots)
    rows = []
    for k, outcome in enumerate(outcomes):
        row = {"method": "hand", "config": "hand", "seed": k, "outcome": outcome,
               "success": outcome == "success", "steps": 40, "time": 10.0,
               "nav_time": 10.0 if outcome == "success" else math.nan}
        for i in range(n_rob):
            reach, t_min, ds, dsum = robots[i][k]
            row.update({f"reached_{i}": reach is not None, f"collision_{i}": "",
                        f"path_length_{i}": 10.0, f"reach_time_{i}": math.nan if reach is None else reach,
                        f"t_min_{i}": t_min, f"min_human_dist_{i}": 0.5 if ds == 0 else 0.1,
                        f"discomfort_steps_{i}": ds, f"discomfort_dist_sum_{i}": dsum, f"jerk_{i}": 1.0})
        rows.append(row)
    return pd.DataFrame(rows, columns=columns(n_rob))


def test_all_success():
    df = episodes(["success", "success"], [[(12.0, 10.0, 2, 0.5), (14.0, 10.0, 0, 0.0)]])
    f_t = 1 - (2 / 40 + 4 / 40) / 2  # 0.925
    f_scc = 1 - 0.5 * (sigma(0.45 / 0.5 - 1) + 1 / 2)  # one uncomfortable episode, K1 = 2
    f_f = 0.0
    expected = 100 * (0.35 * f_t + 0.65 * f_scc + 0.25 * f_f)
    assert expected == pytest.approx(65.686824, abs=1e-5)
    assert social_score(df, T_MAX, D_U) == pytest.approx(expected, abs=1e-9)
    terms = social_terms(episode_arrays(df), T_MAX, D_U)
    assert terms["F_T"][0, 0] == pytest.approx(0.925)
    assert terms["K1"][0] == 2 and terms["K2"][0, 0] == 1


def test_all_collision():
    # K1 = 0: no time or social credit without a success (F_T = F_SCC = 0)
    df = episodes(["collision_human", "collision_robot"], [[(None, 10.0, 1, -0.05), (None, 10.0, 0, 0.0)]])
    f_t = 0.0
    f_scc = 0.0
    f_f = -2 / 2
    assert social_score(df, T_MAX, D_U) == pytest.approx(100 * (0.35 * f_t + 0.65 * f_scc + 0.25 * f_f))
    assert social_score(df, T_MAX, D_U) == pytest.approx(-25.0)


def test_no_discomfort_at_all_gives_full_comfort():
    df = episodes(["success"], [[(10.0, 10.0, 0, 0.0)]])
    assert social_score(df, T_MAX, D_U) == pytest.approx(100 * (0.35 * 1.0 + 0.65 * 1.0))


def test_mixed_two_robots():
    outcomes = ["success", "success", "timeout", "collision_human"]
    r0 = [(11.0, 10.0, 0, 0.0), (20.0, 10.0, 3, 0.9), (None, 10.0, 1, 0.3), (None, 10.0, 2, 0.2)]
    r1 = [(15.0, 10.0, 0, 0.0), (10.0, 11.0, 0, 0.0), (None, 10.0, 0, 0.0), (None, 10.0, 0, 0.0)]
    df = episodes(outcomes, [r0, r1])
    k1 = 2
    f_f = -(1 + 1) / 4
    # robot 0: uncomfortable in three episodes, one of them a success (the only one that counts)
    f_t0 = 1 - ((11 - 10) / (50 - 10) + (20 - 10) / (50 - 10)) / 2
    mean_sig0 = sigma(0.45 / 0.9 - 1)
    f_scc0 = 1 - 0.5 * (mean_sig0 + 1 / k1)
    sc0 = 100 * (0.35 * f_t0 + 0.65 * f_scc0 + 0.25 * f_f)
    # robot 1: faster than t_min once (negative ratio, F_T stays below the clip), never uncomfortable
    f_t1 = 1 - ((15 - 10) / (50 - 10) + (10 - 11) / (50 - 11)) / 2
    sc1 = 100 * (0.35 * f_t1 + 0.65 * 1.0 + 0.25 * f_f)
    assert sc0 == pytest.approx(54.167428, abs=1e-5)
    assert sc1 == pytest.approx(85.761218, abs=1e-5)
    assert social_score(df, T_MAX, D_U) == pytest.approx((sc0 + sc1) / 2, abs=1e-9)


def test_literal_reading_is_unbounded_and_kept_only_for_diagnostics():
    # 1 success, 3 uncomfortable episodes: literally K2/K1 = 3 and F_SCC < 0
    outcomes = ["success", "collision_human", "collision_human", "collision_human"]
    df = episodes(outcomes, [[(10.0, 10.0, 1, 0.45), (None, 10.0, 1, 0.45), (None, 10.0, 1, 0.45),
                              (None, 10.0, 1, 0.45)]])
    literal = social_terms(episode_arrays(df), T_MAX, D_U, k2_over="all")
    assert literal["F_SCC"][0, 0] == pytest.approx(1 - 0.5 * (0.5 + 4 / 1))
    bounded = social_terms(episode_arrays(df), T_MAX, D_U)
    assert bounded["F_SCC"][0, 0] == pytest.approx(1 - 0.5 * (0.5 + 1 / 1))


def test_f_t_is_clipped():
    # every success faster than t_min: 1 - mean(negative) > 1 -> clipped to 1
    df = episodes(["success"], [[(8.0, 10.0, 0, 0.0)]])
    assert social_terms(episode_arrays(df), T_MAX, D_U)["F_T"][0, 0] == 1.0


def test_summary_is_deterministic_and_cis_bracket_values():
    outcomes = ["success", "success", "timeout", "collision_human"] * 5
    r0 = [(11.0, 10.0, 0, 0.0), (20.0, 10.0, 3, 0.9), (None, 10.0, 1, 0.3), (None, 10.0, 2, 0.2)] * 5
    df = episodes(outcomes, [r0])
    a = summarize(df, T_MAX, D_U)
    b = summarize(df, T_MAX, D_U)
    assert a == b
    assert a["social_score"]["label"] == SOCIAL_LABEL
    sr = a["metrics"]["success_rate"]
    assert sr["value"] == pytest.approx(0.5)
    assert sr["ci_low"] <= sr["value"] <= sr["ci_high"]
    s = a["social_score"]
    assert s["ci_low"] <= s["value"] <= s["ci_high"]
    assert a["metrics"]["nav_time"]["value"] == pytest.approx(10.0)
    assert a["outcomes"] == {"success": 10, "timeout": 5, "collision_human": 5}
    assert np.isfinite(s["value"])
