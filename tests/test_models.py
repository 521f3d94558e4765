"""Observation layout helpers and the features extractors (STTransformer, SRNN, MLP)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from mrsan.models import MLPExtractor, SRNN, STTransformer, get_extractor_class
from mrsan.models.mlp import GlobalMLPExtractor
from mrsan.env.observations import GLOBAL_KEY, LOCAL_KEYS, global_dim, observation_space, robot_slots
from mrsan.models.ego_features import ENTITY_FEAT_DIM, SELF_FEAT_DIM, ego_features
from mrsan.models.obs_layout import local_obs, local_space, obs_dims, sample_observation, split_global

torch.set_num_threads(1)

EXTRACTORS = [
    pytest.param(STTransformer, {}, id="st_transformer"),
    pytest.param(STTransformer, dict(d_model=16, n_heads=2, features_dim=24), id="st_transformer_2heads"),
    pytest.param(SRNN, {}, id="srnn"),
    pytest.param(MLPExtractor, {}, id="mlp"),
    pytest.param(STTransformer, dict(arena_features=True), id="st_transformer_arena"),
    pytest.param(SRNN, dict(arena_features=True), id="srnn_arena"),
    pytest.param(MLPExtractor, dict(arena_features=True), id="mlp_arena"),
]


def _space(n=3, m=4, hist=4):
    return observation_space(n, m, hist, with_global=True)


def _batch(space, b=6, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return {k: torch.as_tensor(v) for k, v in sample_observation(space, rng, (b,), **kw).items()}


def _make(cls, kwargs, space, seed=0):
    torch.manual_seed(seed)
    return cls(space, **kwargs).eval()


# ---------------------------------------------------------------- layout helpers


def test_space_layout():
    sp = observation_space(3, 10, 5, with_global=True)
    assert sp["self"].shape == (5, 9) and sp["self_mask"].shape == (5,)
    assert sp["humans"].shape == (5, 10, 5) and sp["humans_mask"].shape == (5, 10)
    assert sp["robots"].shape == (5, 2, 5) and sp["robots_mask"].shape == (5, 2)
    assert sp["global"].shape == (3 * 10 + 10 * 5 + 3,) == (global_dim(3, 10),)
    assert all(s.dtype == np.float32 for s in sp.spaces.values())
    assert set(local_space(sp).spaces) == set(sp.spaces) - {GLOBAL_KEY} == set(LOCAL_KEYS)
    assert GLOBAL_KEY not in observation_space(3, 10, 5).spaces
    assert robot_slots(1) == 1 and robot_slots(5) == 4
    d = obs_dims(sp)
    assert (d.history, d.num_humans, d.num_other, d.num_robots) == (5, 10, 2, 3)
    assert obs_dims(observation_space(5, 0, 2, with_global=True)).num_robots == 5
    assert obs_dims(local_space(sp)).num_robots is None
    with pytest.raises(ValueError):
        observation_space(0, 3, 5)


def test_split_global_numpy_and_torch():
    n, m = 3, 4
    robots = np.arange(n * 10, dtype=np.float32).reshape(n, 10)
    humans = 100 + np.arange(m * 5, dtype=np.float32).reshape(m, 5)
    rid = np.eye(n, dtype=np.float32)[1]
    g = np.concatenate([robots.ravel(), humans.ravel(), rid])
    parts = split_global(g, n, m)
    np.testing.assert_array_equal(parts.robots, robots)
    np.testing.assert_array_equal(parts.humans, humans)
    np.testing.assert_array_equal(parts.robot_id, rid)
    tb = torch.as_tensor(np.stack([g, g]))
    tp = split_global(tb, n, m)
    assert tp.robots.shape == (2, n, 10) and tp.humans.shape == (2, m, 5) and tp.robot_id.shape == (2, n)
    assert torch.equal(tp.humans[1], torch.as_tensor(humans))
    with pytest.raises(ValueError):
        split_global(g[:-1], n, m)


def test_sample_observation_obeys_layout():
    sp = _space(3, 5, 5)
    obs = sample_observation(sp, np.random.default_rng(1), (64,))
    assert sp.contains({k: v[0] for k, v in obs.items()})
    assert (obs["self_mask"][:, -1] == 1).all()
    assert (np.diff(obs["self_mask"], axis=1) >= 0).all()  # padded frames come first
    assert (obs["humans"][obs["humans_mask"] == 0] == 0).all()
    assert (obs["humans_mask"] <= obs["self_mask"][..., None]).all()
    assert (obs["self"][obs["self_mask"] == 0] == 0).all()
    np.testing.assert_array_equal(obs["global"][:, -3:].sum(-1), 1.0)


def test_obs_layout_does_not_import_torch():
    code = "import sys, mrsan.models.obs_layout, mrsan.models; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_ego_features_match_a_scalar_reference():
    sp = _space(3, 4, 4)
    obs = _batch(sp, b=5, seed=3)
    sf, sm, hf, hm, rf, rm = ego_features(obs)
    assert sf.shape == (5, 4, SELF_FEAT_DIM) and hf.shape == (5, 4, 4, ENTITY_FEAT_DIM) and rf.shape == (5, 4, 2, ENTITY_FEAT_DIM)
    o = {k: v.double().numpy() for k, v in obs.items()}
    checked = 0
    for b in range(5):
        s = o["self"][b]
        cur = s[-1]
        th = cur[8]
        rot = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])  # world -> robot frame
        for t in range(4):
            if o["self_mask"][b, t] == 0:
                assert torch.all(sf[b, t] == 0) and torch.all(hf[b, t] == 0)
                continue
            g = rot @ (s[t, 5:7] - s[t, 0:2])
            v = rot @ s[t, 2:4]
            dp = rot @ (s[t, 0:2] - cur[0:2])
            gd, sp_ = np.linalg.norm(s[t, 5:7] - s[t, 0:2]), np.linalg.norm(s[t, 2:4])
            dth = s[t, 8] - th
            ref = [g[0], v[0], dp[0], g[1], v[1], dp[1], gd, sp_, g[0] / gd, g[1] / gd, np.cos(dth), np.sin(dth), s[t, 4], s[t, 7]]
            np.testing.assert_allclose(sf[b, t].numpy(), ref, atol=1e-4)
            for j in range(4):
                h = o["humans"][b, t, j]
                if o["humans_mask"][b, t, j] == 0:
                    assert torch.all(hf[b, t, j] == 0)
                    continue
                vecs = [rot @ h[0:2], rot @ h[2:4], rot @ (h[0:2] + s[t, 0:2] - cur[0:2]), rot @ (h[2:4] - s[t, 2:4])]
                d = np.linalg.norm(h[0:2])
                ref = [x[0] for x in vecs] + [x[1] for x in vecs] + [d, d - h[4] - s[t, 4], h[4]]
                np.testing.assert_allclose(hf[b, t, j].numpy(), ref, atol=1e-4)
                checked += 1
    assert checked > 10


def test_arena_features_are_the_centre_in_the_heading_frame_and_the_distance_from_it():
    sp = _space(3, 4, 4)
    obs = _batch(sp, b=5, seed=4)
    plain = ego_features(obs)[0]
    sf = ego_features(obs, arena=True)[0]
    assert sf.shape == (5, 4, SELF_FEAT_DIM + 3)
    torch.testing.assert_close(sf[..., :SELF_FEAT_DIM], plain)  # the 14 columns are unchanged
    o = {k: v.double().numpy() for k, v in obs.items()}
    for b in range(5):
        th = o["self"][b, -1, 8]
        rot = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
        for t in range(4):
            if o["self_mask"][b, t] == 0:
                assert torch.all(sf[b, t] == 0)
                continue
            p = o["self"][b, t, 0:2]
            np.testing.assert_allclose(sf[b, t, SELF_FEAT_DIM:].numpy(), [*(rot @ -p), np.linalg.norm(p)], atol=1e-4)


def test_arena_features_change_the_output_and_the_default_keeps_the_old_layout():
    sp = _space(3, 4, 4)
    obs = _batch(sp, b=4, seed=5)
    moved = dict(obs)
    moved["self"] = obs["self"].clone()
    moved["self"][..., [0, 1, 5, 6]] += 1.5  # the robot and its goal shifted together: only p changes
    for cls in (STTransformer, SRNN, MLPExtractor):
        with torch.no_grad():
            old = _make(cls, {}, sp)
            assert torch.allclose(old(obs), old(moved), atol=1e-5)  # egocentric only: blind to the shift
            new = _make(cls, dict(arena_features=True), sp)
            assert not torch.allclose(new(obs), new(moved), atol=1e-4)


def test_get_extractor_class():
    assert get_extractor_class("st_transformer") is STTransformer
    assert get_extractor_class("srnn") is SRNN and get_extractor_class("MLPExtractor") is MLPExtractor
    with pytest.raises(ValueError):
        get_extractor_class("cnn")


# ---------------------------------------------------------------- extractors


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_output_shape_dtype(cls, kwargs):
    sp = observation_space(3, 10, 5, with_global=True)
    ex = _make(cls, kwargs, sp)
    out = ex(_batch(sp, b=7))
    assert out.shape == (7, ex.features_dim) and out.dtype == torch.float32
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
@pytest.mark.parametrize("n,m", [(1, 3), (5, 0), (2, 1)])
def test_other_team_and_crowd_sizes(cls, kwargs, n, m):
    sp = observation_space(n, m, 3, with_global=True)
    out = _make(cls, kwargs, sp)(_batch(sp, b=4))
    assert out.shape == (4, _make(cls, kwargs, sp).features_dim) and torch.isfinite(out).all()


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_all_masked_inputs_are_finite_with_finite_gradients(cls, kwargs):
    sp = _space()
    ex = _make(cls, kwargs, sp).train()
    obs = _batch(sp, b=5)
    g = torch.Generator().manual_seed(0)
    for k in LOCAL_KEYS:
        obs[k] = torch.zeros_like(obs[k]) if k.endswith("mask") else 100 * torch.randn(obs[k].shape, generator=g)
    obs2 = {k: v.clone() for k, v in obs.items()}
    obs2["self_mask"][:, -1] = 1.0  # only the robot itself, no visible agent
    for o in (obs, obs2):
        out = ex(o)
        assert torch.isfinite(out).all()
        ex.zero_grad()
        out.square().sum().backward()
        assert all(torch.isfinite(p.grad).all() for p in ex.parameters() if p.grad is not None)


def _randomize_masked(obs, seed):
    """New contents in every masked slot (humans, robots, padded self frames), and
    entity slots in padded frames switched on: none of it may reach the output."""
    g = torch.Generator().manual_seed(seed)
    out = {k: v.clone() for k, v in obs.items()}
    sm = obs["self_mask"]
    out["self"] = torch.where(sm.unsqueeze(-1) > 0, obs["self"], 50 * torch.randn(obs["self"].shape, generator=g))
    for key in ("humans", "robots"):
        m = obs[key + "_mask"]
        noise = 50 * torch.randn(obs[key].shape, generator=g)
        out[key] = torch.where(m.unsqueeze(-1) > 0, obs[key], noise)
        # padded frames: the entity mask may say anything
        pad = (sm == 0).unsqueeze(-1).expand_as(m)
        out[key + "_mask"] = torch.where(pad, torch.randint(0, 2, m.shape, generator=g).float(), m)
    out[GLOBAL_KEY] = 50 * torch.randn(obs[GLOBAL_KEY].shape, generator=g)
    return out


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_masked_content_never_changes_the_output(cls, kwargs):
    sp = _space(3, 6, 5)
    ex = _make(cls, kwargs, sp)
    obs = _batch(sp, b=16, seed=2, p_visible=0.5)
    assert (obs["self_mask"] == 0).any() and (obs["humans_mask"] == 0).any() and (obs["robots_mask"] == 0).any()
    with torch.no_grad():
        ref = ex(obs)
        for seed in range(3):
            out = ex(_randomize_masked(obs, seed))
            torch.testing.assert_close(out, ref, rtol=0, atol=1e-6)


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_visible_content_does_change_the_output(cls, kwargs):
    sp = _space()
    ex = _make(cls, kwargs, sp)
    obs = _batch(sp, b=8, p_visible=1.0)
    moved = {k: v.clone() for k, v in obs.items()}
    moved["humans"][:, -1, 0, 0:2] += 0.5  # human 0, current frame, visible
    moved["robots"][:, -1, 0, 2:4] += 0.5
    with torch.no_grad():
        diff = (ex(obs) - ex(moved)).abs().amax(-1)
    assert (diff > 1e-6).all()


@pytest.mark.parametrize("cls,kwargs", [p for p in EXTRACTORS if not p.id.startswith("mlp")])
def test_human_slot_order_does_not_matter(cls, kwargs):
    sp = _space(3, 5, 4)
    ex = _make(cls, kwargs, sp)
    obs = _batch(sp, b=8, seed=4)
    perm = torch.tensor([3, 0, 4, 2, 1])
    shuffled = dict(obs, humans=obs["humans"][:, :, perm], humans_mask=obs["humans_mask"][:, :, perm])
    with torch.no_grad():
        torch.testing.assert_close(ex(shuffled), ex(obs), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_gradients_reach_every_parameter(cls, kwargs):
    sp = _space(3, 4, 4)
    ex = _make(cls, kwargs, sp).train()
    obs = _batch(sp, b=32, seed=5, p_visible=0.7)
    torch.manual_seed(1)
    (ex(obs) * torch.randn(32, ex.features_dim)).sum().backward()
    for name, p in ex.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_batch_items_are_independent(cls, kwargs):
    sp = _space()
    ex = _make(cls, kwargs, sp)
    obs = _batch(sp, b=6, seed=6)
    other = _batch(sp, b=6, seed=7)
    mixed = {k: torch.cat([other[k][:1], obs[k][1:]]) for k in obs}  # item 0 replaced
    with torch.no_grad():
        ref = ex(obs)
        torch.testing.assert_close(ex(mixed)[1:], ref[1:], rtol=0, atol=1e-6)
        torch.testing.assert_close(ex({k: v[2:3] for k, v in obs.items()}), ref[2:3], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("cls,kwargs", EXTRACTORS)
def test_extractors_ignore_global(cls, kwargs):
    sp = _space()
    ex = _make(cls, kwargs, sp)
    obs = _batch(sp)
    with torch.no_grad():
        ref = ex(obs)
        torch.testing.assert_close(ex(local_obs(obs)), ref, rtol=0, atol=0)
        torch.testing.assert_close(ex(dict(obs, **{GLOBAL_KEY: torch.randn_like(obs[GLOBAL_KEY])})), ref, rtol=0, atol=0)
    # a space without 'global' builds the same network
    assert _make(cls, kwargs, local_space(sp)).features_dim == ex.features_dim


def test_global_mlp_reads_only_global():
    sp = _space()
    torch.manual_seed(0)
    ex = GlobalMLPExtractor(sp)
    obs = _batch(sp, b=5)
    with torch.no_grad():
        ref = ex(obs)
        changed = _batch(sp, b=5, seed=9)
        changed[GLOBAL_KEY] = obs[GLOBAL_KEY]
        torch.testing.assert_close(ex(changed), ref, rtol=0, atol=0)
        g2 = obs[GLOBAL_KEY].clone()
        g2[:, 0] += 1.0
        assert (ex(dict(obs, **{GLOBAL_KEY: g2})) - ref).abs().amax(-1).gt(0).all()
    assert ref.shape == (5, ex.features_dim)


def test_global_critic_position_scale_scales_positions_only():
    import numpy as np
    import torch

    from mrsan.env.observations import observation_space
    from mrsan.models.mlp import GlobalMLPExtractor
    from mrsan.models.obs_layout import split_global

    space = observation_space(2, 3, 5, with_global=True)  # what the training adapter gives the critic
    ext = GlobalMLPExtractor(space, position_scale=0.2)
    g = torch.arange(space["global"].shape[0], dtype=torch.float32)[None] + 1.0
    robots, humans, rid = split_global(g * ext.input_scale, 2, 3)
    raw_r, raw_h, raw_id = split_global(g, 2, 3)
    np.testing.assert_allclose(robots[..., [0, 1, 5, 6]], 0.2 * raw_r[..., [0, 1, 5, 6]])
    np.testing.assert_allclose(robots[..., [2, 3, 4, 7, 8, 9]], raw_r[..., [2, 3, 4, 7, 8, 9]])
    np.testing.assert_allclose(humans[..., :2], 0.2 * raw_h[..., :2])
    np.testing.assert_allclose(humans[..., 2:], raw_h[..., 2:])
    np.testing.assert_allclose(rid, raw_id)
    assert torch.equal(GlobalMLPExtractor(space).input_scale, torch.ones_like(g[0]))


def test_disc_mean_bounds_the_norm_and_keeps_the_direction():
    import torch

    from mrsan.marl.policies import DiscMean

    u = torch.tensor([[40.0, 12.0], [0.3, -0.4], [0.0, 0.0], [-1e-7, 1e-7]])
    m = DiscMean()(u)
    norms = torch.linalg.vector_norm(m, dim=-1)
    assert (norms <= 1.0).all() and torch.isfinite(m).all()
    cos = (m[:2] * u[:2]).sum(-1) / (norms[:2] * torch.linalg.vector_norm(u[:2], dim=-1))
    assert torch.allclose(cos, torch.ones(2))  # direction unchanged
    assert torch.allclose(norms[1], torch.tanh(torch.tensor(0.5)))


def test_policy_with_disc_mean_saves_loads_and_exports_the_bounded_mean(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from mrsan.env.config import make_env_config
    from mrsan.marl.policies import MAPPOPolicy
    from mrsan.marl.vec_factory import make_vec_env
    from mrsan.models.mlp import MLPExtractor

    venv = make_vec_env(make_env_config(num_robots=2, num_humans=2), num_copies=1, backend="native")
    model = PPO(MAPPOPolicy, venv, n_steps=8, batch_size=8, device="cpu",
                policy_kwargs=dict(features_extractor_class=MLPExtractor, action_mean="disc"))
    with torch.no_grad():
        model.policy.action_net[0].bias.fill_(30.0)  # a head that would put the mean far out
    obs = venv.reset()
    mean = model.policy.actor_mean({k: v for k, v in obs.items() if k != "global"})
    assert torch.linalg.vector_norm(mean, dim=-1).max() <= 1.0 and mean.abs().max() > 0.5
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded.policy.action_mean == "disc"
    local = {k: torch.as_tensor(v) for k, v in obs.items() if k != "global"}
    assert torch.allclose(loaded.policy.actor_module()(local), mean, atol=1e-6)
    model.learn(16)  # the rollout/update path runs through the bounded mean


def test_global_critic_with_the_agents_own_view_appends_local_features():
    import torch

    from mrsan.env.observations import observation_space
    from mrsan.models.mlp import GlobalMLPExtractor

    space = observation_space(3, 4, 5, with_global=True)
    plain = GlobalMLPExtractor(space)
    agent = GlobalMLPExtractor(space, local_net_arch=(32,))
    assert agent.features_dim == plain.features_dim + 32
    obs = {k: torch.as_tensor(v.sample()[None]) for k, v in space.spaces.items()}
    out = agent(obs)
    assert out.shape == (1, agent.features_dim)
    moved = dict(obs, humans=obs["humans"] + 1.0)  # the agent's own view changes, global does not
    assert not torch.equal(agent(moved)[:, -32:], out[:, -32:])
    assert torch.equal(agent(moved)[:, :-32], out[:, :-32])


def test_global_critic_can_read_the_agents_view_through_an_actor_extractor():
    import pytest
    import torch

    from mrsan.env.observations import observation_space
    from mrsan.models import STTransformer
    from mrsan.models.mlp import GlobalMLPExtractor

    space = observation_space(3, 4, 5, with_global=True)
    plain = GlobalMLPExtractor(space)
    agent = GlobalMLPExtractor(space, local_extractor="st_transformer", local_extractor_kwargs={"features_dim": 48})
    assert isinstance(agent.local, STTransformer) and agent.features_dim == plain.features_dim + 48
    obs = {k: torch.as_tensor(v.sample()[None]) for k, v in space.spaces.items()}
    out = agent(obs)
    moved = dict(obs, self=obs["self"] + 1.0)  # the agent's own view changes, global does not
    assert not torch.equal(agent(moved)[:, -48:], out[:, -48:])
    assert torch.equal(agent(moved)[:, :-48], out[:, :-48])
    with pytest.raises(ValueError, match="not both"):
        GlobalMLPExtractor(space, local_net_arch=(32,), local_extractor="mlp")
    with pytest.raises(ValueError, match="unknown extractor 'transformer'"):
        GlobalMLPExtractor(space, local_extractor="transformer")
