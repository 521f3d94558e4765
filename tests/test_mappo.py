"""MAPPO's update: the paper preset is exactly SB3's PPO, masks read the at-goal flag, and the
masked update equals SB3's when no robot is parked."""

import numpy as np
import torch
from stable_baselines3 import PPO

from mrsan.env.config import make_env_config
from mrsan.env.observations import global_dim
from mrsan.marl.mappo import MAPPO, active_mask
from mrsan.marl.policies import MAPPOPolicy
from mrsan.marl.train_config import PPOConfig, ppo_config
from mrsan.marl.vec import BatchedVecEnv
from mrsan.models.mlp import MLPExtractor

# The settings every learned method trained with before the learning benchmark existed.
TODAYS_SETTINGS = dict(learning_rate=5e-4, lr_schedule="constant", n_steps=32, n_epochs=5, minibatches=1,
                       clip_range=0.2, ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5, separate_grad_clip=False,
                       active_masks=False, gae_lambda=0.95, normalize_advantage=True, semi_mdp_discount=True)


def test_paper_preset_is_todays_settings():
    assert ppo_config({"preset": "paper"}) == PPOConfig(**TODAYS_SETTINGS)
    assert ppo_config({"preset": "paper", "minibatches": 4}).minibatches == 4
    assert ppo_config({}) == PPOConfig()
    assert ppo_config({}).minibatches == 8 and ppo_config({}).active_masks and ppo_config({}).learning_rate == 2.5e-4


def test_active_mask_reads_the_robots_own_at_goal_flag():
    n, m = 3, 2
    g = np.zeros((n, global_dim(n, m)), dtype=np.float32)
    for i in range(n):
        g[i, n * 10 + m * 5 + i] = 1.0  # one-hot id of the robot this row belongs to
        g[i, 1 * 10 + 9] = 1.0          # robot 1 is at its goal
    np.testing.assert_array_equal(active_mask(torch.as_tensor(g), n, m).numpy(), [1.0, 0.0, 1.0])


def _model(cls, seed=0, **kwargs):
    cfg = make_env_config(num_robots=2, num_humans=3, fov_deg=360)
    venv = BatchedVecEnv(cfg, 2)
    venv.seed(seed)
    return cls(MAPPOPolicy, venv, n_steps=16, batch_size=16, n_epochs=2, seed=seed, device="cpu",
               policy_kwargs=dict(features_extractor_class=MLPExtractor,
                                  features_extractor_kwargs=dict(net_arch=(32,))), **kwargs)


def _trained(cls, steps=128, **kwargs):
    """Build and train one model (torch's global RNG is seeded at construction, so build-then-train
    each model in turn)."""
    model = _model(cls, **kwargs)
    model.learn(steps)
    return model


def _params(model):
    return [p.detach().clone() for p in model.policy.parameters()]


def test_paper_flags_run_sb3s_own_update():
    a = _trained(PPO)
    b = _trained(MAPPO, active_masks=False, separate_grad_clip=False, num_robots=2, num_humans=3)
    for x, y in zip(_params(a), _params(b)):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert b.last_update["approx_kl"] >= 0


def test_masked_update_equals_sb3_when_every_robot_is_active():
    a = _trained(PPO)
    b = _trained(MAPPO, active_masks=True, separate_grad_clip=False, num_robots=2, num_humans=3)
    assert b.last_update["active_fraction"] == 1.0  # no robot reaches a goal in 64 decisions
    for x, y in zip(_params(a), _params(b)):
        torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-5)


def test_separate_clipping_changes_the_update():
    a = _trained(MAPPO, 64, active_masks=True, separate_grad_clip=False, num_robots=2, num_humans=3,
                 max_grad_norm=0.01)
    b = _trained(MAPPO, 64, active_masks=True, separate_grad_clip=True, num_robots=2, num_humans=3,
                 max_grad_norm=0.01)
    assert any(not torch.equal(x, y) for x, y in zip(_params(a), _params(b)))


def test_target_kl_stops_the_masked_update_where_sb3_stops():
    a = _trained(PPO, target_kl=1e-4)
    b = _trained(MAPPO, active_masks=True, num_robots=2, num_humans=3, target_kl=1e-4)
    for x, y in zip(_params(a), _params(b)):
        torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-5)
    assert 1 <= b.logger.name_to_value["train/epochs_done"] <= 2
    assert b._n_updates == 2 * (128 // 64)  # still n_epochs per update: updates = _n_updates // n_epochs
    c = _trained(MAPPO, active_masks=True, num_robots=2, num_humans=3)
    assert any(not torch.equal(x, y) for x, y in zip(_params(b), _params(c)))


def test_target_kl_must_be_positive():
    import pytest

    from mrsan.typed_config import ConfigError

    with pytest.raises(ConfigError, match="target_kl=0.0 must be > 0"):
        ppo_config({"target_kl": 0.0})
    assert ppo_config({"target_kl": 0.01}).target_kl == 0.01 and PPOConfig().target_kl is None


def test_a_critic_warmup_leaves_the_actor_out_of_adam_so_its_first_steps_are_a_fresh_adams():
    """With zero gradients instead, Adam's step count would run on during the warm-up with its
    moments at 0, and its bias correction would make the actor's first steps ~5x too large."""
    model = _model(MAPPO, active_masks=True, critic_warmup_updates=2, num_robots=2, num_humans=3)
    actor = model.policy.actor_parameters()
    actor_ids = {id(p) for p in actor}
    before = [p.detach().clone() for p in actor]
    model.learn(2 * model.n_steps * model.env.num_envs)  # the two warm-up updates
    state = model.policy.optimizer.state
    assert all(p not in state for p in actor)  # the optimizer never touched the actor
    assert all(torch.equal(a, p) for a, p in zip(before, actor))
    critic = [p for p in model.policy.parameters() if id(p) not in actor_ids]
    assert any(p in state for p in critic)
    model.learn(model.n_steps * model.env.num_envs, reset_num_timesteps=False)  # the first actor update
    steps = {int(state[p]["step"]) for p in actor if p in state}
    n_batches = model.n_epochs * int(np.ceil(model.n_steps * model.env.num_envs / model.batch_size))
    assert steps == {n_batches}  # counted from the first actor update: bias correction as for a fresh Adam


def test_value_norm_standardises_the_targets_and_inverts_exactly():
    import pytest

    from mrsan.marl.mappo import ValueNorm

    vn = ValueNorm()
    assert vn.mean_std() == (0.0, 1.0)  # nothing seen: the identity
    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, size=4000)
    vn.update(x)
    mean, std = vn.mean_std()  # debiased: one update gives the batch's own statistics
    assert mean == pytest.approx(x.mean(), rel=1e-9) and std == pytest.approx(x.std(), rel=1e-6)
    vn.update(rng.normal(-5.0, 2.0, size=4000))  # a slow EMA: close to the mean of everything seen
    assert vn.mean_std()[0] == pytest.approx(0.0, abs=0.1) and vn.mean_std()[1] == pytest.approx(np.hypot(5, 2), rel=0.02)
    t = torch.linspace(-3, 3, 7)
    torch.testing.assert_close(vn.denormalize(vn.normalize(t)), t)
    const = ValueNorm()
    const.update(np.full(10, 3.0))  # constant targets: the variance floor, not a division by 0
    assert const.mean_std() == pytest.approx((3.0, 0.1))
    with pytest.raises(ValueError, match="1 non-finite"):
        ValueNorm().update(np.array([1.0, np.nan]))


def test_value_norm_rollouts_read_returns_while_the_critic_learns_standardised_ones(tmp_path):
    from mrsan.marl.mappo import _values_denormalized

    plain = _trained(MAPPO, 32, active_masks=True, num_robots=2, num_humans=3)
    normed = _trained(MAPPO, 32, active_masks=True, num_robots=2, num_humans=3, value_norm=True)
    # the statistics start at the identity, so the first rollout is the same; its returns set them
    np.testing.assert_allclose(normed.rollout_buffer.returns, plain.rollout_buffer.returns, rtol=1e-5, atol=1e-6)
    mean, std = normed.value_normalizer.mean_std()
    assert abs(mean - normed.rollout_buffer.returns.mean()) < 1e-6
    assert abs(std - normed.rollout_buffer.returns.std()) < 1e-4 * max(1.0, std)
    assert any(not torch.equal(x, y) for x, y in zip(_params(plain), _params(normed)))  # targets differ
    assert normed.logger.name_to_value["train/value_norm_std"] == std
    # during a rollout the policy's values come out in the returns' scale, afterwards raw again
    policy = normed.policy
    obs, _ = policy.obs_to_tensor(normed._last_obs)
    with torch.no_grad():
        raw = policy.predict_values(obs)
        with _values_denormalized(policy, normed.value_normalizer):
            torch.testing.assert_close(policy.predict_values(obs), raw * std + mean)
            torch.testing.assert_close(policy(obs, deterministic=True)[1], raw * std + mean)
        torch.testing.assert_close(policy.predict_values(obs), raw)
    assert "forward" not in policy.__dict__ and "predict_values" not in policy.__dict__
    # saved with the model: a resumed run goes on with the same statistics
    normed.save(tmp_path / "m.zip")
    assert MAPPO.load(tmp_path / "m.zip").value_normalizer.mean_std() == (mean, std)
