"""MAPPOPolicy: CTDE separation, save/load, actor-only execution, export, PPO end to end."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from mrsan.marl.policies import ACTION_NET_GAIN, ActorModule, MAPPOPolicy
from mrsan.models import MLPExtractor, SRNN, STTransformer
from mrsan.models.mlp import GlobalMLPExtractor
from mrsan.env.observations import GLOBAL_KEY, LOCAL_KEYS, observation_space
from mrsan.models.obs_layout import sample_observation

torch.set_num_threads(1)

N_ROBOTS, N_HUMANS, HISTORY = 3, 3, 3
SMALL = {
    STTransformer: dict(d_model=16, n_heads=1, features_dim=32),
    SRNN: dict(embed_dim=16, edge_rnn_size=16, node_rnn_size=16, features_dim=32),
    MLPExtractor: dict(net_arch=(64, 32)),
}
ACTORS = [pytest.param(c, id=c.__name__) for c in (STTransformer, SRNN, MLPExtractor)]


class DummyRobotEnv(gym.Env):
    """One robot's view with the project's Dict layout; random observations and rewards."""

    def __init__(self, seed: int = 0, episode_len: int = 16):
        self.observation_space = observation_space(N_ROBOTS, N_HUMANS, HISTORY, with_global=True)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._rng = np.random.default_rng(seed)
        self._len, self._t = episode_len, 0

    def _obs(self):
        return sample_observation(self.observation_space, self._rng)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._t = 0
        return self._obs(), {}

    def step(self, action):
        assert self.action_space.shape == np.shape(action)
        self._t += 1
        reward = float(-np.sum(np.square(action)) + self._rng.normal(0, 0.1))
        return self._obs(), reward, False, self._t >= self._len, {}


def _model(actor_cls, centralized=True, n_steps=64, critic_local=None, reads_actor=False, **ppo_kwargs):
    env = DummyVecEnv([lambda: DummyRobotEnv(0)])
    policy_kwargs = dict(
        features_extractor_class=actor_cls,
        features_extractor_kwargs=SMALL[actor_cls],
        centralized_critic=centralized,
        net_arch=dict(pi=[32], vf=[32]),
        critic_reads_actor_features=reads_actor,
    )
    if centralized:
        policy_kwargs["critic_extractor_kwargs"] = dict(net_arch=(64, 48))
        if critic_local is not None:  # the critic's own extractor over the robot's view (Table I's SAMARL)
            policy_kwargs["critic_extractor_kwargs"].update(local_extractor=critic_local,
                                                            local_extractor_kwargs=SMALL[STTransformer])
    kw = dict(n_steps=n_steps, batch_size=n_steps, n_epochs=1, seed=0, device="cpu")
    kw.update(ppo_kwargs)
    return PPO(MAPPOPolicy, env, policy_kwargs=policy_kwargs, **kw)


def _obs_batch(b=8, seed=1):
    sp = observation_space(N_ROBOTS, N_HUMANS, HISTORY, with_global=True)
    return {k: torch.as_tensor(v) for k, v in sample_observation(sp, np.random.default_rng(seed), (b,)).items()}


def _mean(policy, obs):
    return policy.get_distribution(obs).distribution.mean


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_global_never_changes_the_action(actor_cls):
    policy = _model(actor_cls).policy.eval()
    obs = _obs_batch()
    changed = dict(obs, **{GLOBAL_KEY: 10 * torch.randn_like(obs[GLOBAL_KEY])})
    with torch.no_grad():
        torch.testing.assert_close(policy.actor_forward(changed), policy.actor_forward(obs), rtol=0, atol=0)
        torch.testing.assert_close(_mean(policy, changed), _mean(policy, obs), rtol=0, atol=0)
        a1, _, _ = policy(obs, deterministic=True)
        a2, _, _ = policy(changed, deterministic=True)
        torch.testing.assert_close(a1, a2, rtol=0, atol=0)
        # and the critic does read it
        assert (policy.predict_values(changed) != policy.predict_values(obs)).all()


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_local_keys_never_change_the_centralized_value(actor_cls):
    policy = _model(actor_cls).policy.eval()
    assert isinstance(policy.vf_features_extractor, GlobalMLPExtractor)
    obs = _obs_batch()
    other = _obs_batch(seed=2)
    changed = {k: (obs[k] if k == GLOBAL_KEY else other[k]) for k in obs}
    with torch.no_grad():
        torch.testing.assert_close(policy.predict_values(changed), policy.predict_values(obs), rtol=0, atol=0)
        assert (policy.actor_forward(changed) != policy.actor_forward(obs)).any()


def test_decentralized_critic_reads_local_only():
    policy = _model(STTransformer, centralized=False).policy.eval()
    assert type(policy.vf_features_extractor) is STTransformer
    assert policy.vf_features_extractor is not policy.pi_features_extractor
    obs = _obs_batch()
    with torch.no_grad():
        v = policy.predict_values(obs)
        g = dict(obs, **{GLOBAL_KEY: 10 * torch.randn_like(obs[GLOBAL_KEY])})
        torch.testing.assert_close(policy.predict_values(g), v, rtol=0, atol=0)
        other = _obs_batch(seed=3)
        assert (policy.predict_values(dict(other, **{GLOBAL_KEY: obs[GLOBAL_KEY]})) != v).any()


@pytest.mark.parametrize("centralized", [True, False])
@pytest.mark.parametrize("actor_cls", ACTORS)
def test_actor_and_critic_share_no_parameters(actor_cls, centralized):
    policy = _model(actor_cls, centralized=centralized).policy
    actor = {id(p) for p in policy.actor_parameters()}
    critic = {id(p) for p in policy.critic_parameters()}
    assert actor and critic
    assert actor.isdisjoint(critic)
    assert actor | critic == {id(p) for p in policy.parameters()}  # nothing left over, nothing shared
    assert not policy.share_features_extractor
    # every parameter is in the optimizer exactly once
    opt = [id(p) for group in policy.optimizer.param_groups for p in group["params"]]
    assert sorted(opt) == sorted(actor | critic)


def test_share_features_extractor_is_refused():
    env = DummyRobotEnv()
    with pytest.raises(ValueError):
        MAPPOPolicy(env.observation_space, env.action_space, lambda _: 1e-3, share_features_extractor=True)


@pytest.mark.parametrize("preset", ["paper", "default"])
def test_training_builds_the_model_its_preset_names(preset, tmp_path):
    """What ``mrsan train`` actually builds (read back from its checkpoint), not a dict beside it:
    the preset's numbers, which live only in ``mrsan.marl.train_config``."""
    import yaml

    from mrsan.experiment import load_experiment
    from mrsan.marl.mappo import MAPPO
    from mrsan.marl.train import train
    from mrsan.marl.train_config import ppo_config

    cfg = tmp_path / f"{preset}.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": preset, "method": "samarl", "env": {"num_robots": 2, "num_humans": 2},
        "ppo": {"preset": preset, "n_steps": 8},
        "train": {"env_steps": 100, "num_copies": 2, "eval_episodes": 0, "progress_bar": False}}))
    out = train(load_experiment(cfg), tmp_path / "run")
    model = MAPPO.load(out / "checkpoints" / "last.zip", device="cpu")
    pc = ppo_config({"preset": preset})
    if preset == "paper":  # the paper's §V-A numbers, written out once more here on purpose
        assert (pc.learning_rate, pc.n_epochs, pc.minibatches, pc.ent_coef, pc.gae_lambda) == (5e-4, 5, 1, 0.01, 0.95)
        assert not pc.active_masks and pc.clip_range == 0.2
    assert (model.learning_rate, model.n_epochs, model.ent_coef, model.gae_lambda) == (
        pc.learning_rate, pc.n_epochs, pc.ent_coef, pc.gae_lambda)
    assert (model.vf_coef, model.max_grad_norm) == (pc.vf_coef, pc.max_grad_norm)
    assert model.clip_range(1.0) == pc.clip_range and model.batch_size == -(-8 * 2 * 2 // pc.minibatches)
    assert abs(model.gamma - 0.99 ** 2) < 1e-12  # per decision of T = 2 local steps (semi-MDP)
    assert model.active_masks == pc.active_masks and model.separate_grad_clip == pc.separate_grad_clip
    policy = model.policy
    assert type(policy.pi_features_extractor) is STTransformer  # default actor: SAMARL
    assert isinstance(policy.vf_features_extractor, GlobalMLPExtractor)  # default critic: on global
    assert policy.optimizer.param_groups[0]["lr"] == pc.learning_rate


def test_action_head_has_the_papers_output_gain():
    env = DummyRobotEnv()
    policy = MAPPOPolicy(env.observation_space, env.action_space, lambda _: 5e-4)
    # orthogonal init with gain 0.01 on the action head: singular values all 0.01
    sv = torch.linalg.svdvals(policy.action_net.weight.detach())
    torch.testing.assert_close(sv, torch.full_like(sv, ACTION_NET_GAIN), rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_ppo_save_load_round_trip(actor_cls, tmp_path):
    model = _model(actor_cls)
    model.learn(64)  # move the weights away from their init
    obs = _obs_batch()
    with torch.no_grad():
        act, val = model.policy.actor_forward(obs), model.policy.predict_values(obs)
    path = tmp_path / "mappo.zip"
    model.save(path)
    loaded = PPO.load(path, env=DummyVecEnv([lambda: DummyRobotEnv(1)]), device="cpu")
    assert isinstance(loaded.policy, MAPPOPolicy)
    assert type(loaded.policy.pi_features_extractor) is actor_cls
    with torch.no_grad():
        torch.testing.assert_close(loaded.policy.actor_forward(obs), act, rtol=0, atol=0)
        torch.testing.assert_close(loaded.policy.predict_values(obs), val, rtol=0, atol=0)
    # the policy alone (state_dict + constructor parameters)
    ppath = tmp_path / "policy.pt"
    model.policy.save(str(ppath))
    alone = MAPPOPolicy.load(str(ppath), device="cpu")
    assert alone.centralized_critic and isinstance(alone.vf_features_extractor, GlobalMLPExtractor)
    with torch.no_grad():
        torch.testing.assert_close(alone.actor_forward(obs), act, rtol=0, atol=0)
        torch.testing.assert_close(alone.predict_values(obs), val, rtol=0, atol=0)


def test_save_load_keeps_a_decentralized_critic(tmp_path):
    model = _model(SRNN, centralized=False)
    path = tmp_path / "ppo.zip"
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    assert not loaded.policy.centralized_critic and type(loaded.policy.vf_features_extractor) is SRNN
    obs = _obs_batch()
    with torch.no_grad():
        torch.testing.assert_close(loaded.policy.predict_values(obs), model.policy.predict_values(obs), rtol=0, atol=0)


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_actor_runs_without_global(actor_cls):
    model = _model(actor_cls)
    policy = model.policy.eval()
    obs = _obs_batch(b=5)
    local = {k: obs[k] for k in LOCAL_KEYS}
    with torch.no_grad():
        a = policy.actor_forward(local)
        assert a.shape == (5, 2)
        torch.testing.assert_close(a, policy.actor_forward(obs), rtol=0, atol=0)
        torch.testing.assert_close(policy.actor_mean(local), _mean(policy, obs), rtol=0, atol=0)
        assert policy.actor_forward(local, deterministic=False).shape == (5, 2)
    # numpy, single and batched, equals PPO.predict on the full observation
    np_obs = {k: v.numpy() for k, v in obs.items()}
    expected, _ = model.predict(np_obs, deterministic=True)
    np.testing.assert_array_equal(policy.predict_local({k: np_obs[k] for k in LOCAL_KEYS}), expected)
    single = policy.predict_local({k: np_obs[k][2] for k in LOCAL_KEYS})
    assert single.shape == (2,)
    np.testing.assert_array_equal(single, expected[2])  # padded: no batch-size rounding
    with pytest.raises(KeyError):
        policy.actor_forward({k: local[k] for k in LOCAL_KEYS[:-1]})


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_predict_local_is_batch_invariant(actor_cls):
    """A row's action is bit-identical alone, in a few rows or in a large batch (CPU kernels
    round differently for some batch sizes; predict_local pads every batch to a multiple of 16), so an episode run
    alone (a picture) and the same episode in a batched evaluation (the table) agree."""
    policy = _model(actor_cls).policy
    with torch.no_grad():  # move the action means off their near-zero init, where rounding hides
        for p in policy.action_net.parameters():
            p.mul_(100.0)
    rng = np.random.default_rng(3)
    sp = observation_space(N_ROBOTS, N_HUMANS, HISTORY, with_global=False)
    obs = sample_observation(sp, rng, (96,))
    full = policy.predict_local(obs)
    for n in (1, 2, 3, 5, 8, 13, 16, 17, 20, 33, 50):
        for start in (0, 7, 41):
            part = policy.predict_local({k: v[start:start + n] for k, v in obs.items()})
            np.testing.assert_array_equal(part, full[start:start + n], err_msg=f"{n} rows at {start}")
    np.testing.assert_array_equal(policy.predict_local({k: v[7] for k, v in obs.items()}), full[7])


@pytest.mark.filterwarnings("ignore:The tensor attributes.*_flat_weights:UserWarning")  # nn.GRU under export
@pytest.mark.parametrize("actor_cls", ACTORS)
def test_actor_module_exports(actor_cls):
    policy = _model(actor_cls).policy.eval()
    module = policy.actor_module()
    assert isinstance(module, ActorModule)
    obs = _obs_batch(b=4)
    local = {k: obs[k] for k in LOCAL_KEYS}
    with torch.no_grad():
        ref = module(local)
        torch.testing.assert_close(ref, policy.actor_forward(local).clamp(-1, 1), rtol=0, atol=0)
        # weights are shared, not copied
        assert module.action_net is policy.action_net
        batch = torch.export.Dim("batch", min=2, max=4096)
        exported = torch.export.export(module, (local,), dynamic_shapes=({k: {0: batch} for k in LOCAL_KEYS},))
        torch.testing.assert_close(exported.module()(local), ref, rtol=1e-6, atol=1e-6)
        more = {k: v for k, v in _obs_batch(b=9, seed=5).items() if k in LOCAL_KEYS}
        torch.testing.assert_close(exported.module()(more), module(more), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("actor_cls", ACTORS)
def test_ppo_learn_end_to_end(actor_cls):
    kw = dict(learning_rate=5e-4, n_epochs=2, clip_range=0.2, ent_coef=0.01, gamma=0.99, gae_lambda=0.95)
    model = _model(actor_cls, n_steps=128, **kw)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps >= 256
    after = list(model.policy.parameters())
    assert all(torch.isfinite(p).all() for p in after)
    moved_actor = any(not torch.equal(b, a) for b, a in zip(before, after) if id(a) in {id(p) for p in model.policy.actor_parameters()})
    moved_critic = any(not torch.equal(b, a) for b, a in zip(before, after) if id(a) in {id(p) for p in model.policy.critic_parameters()})
    assert moved_actor and moved_critic


def test_training_extractors_run_in_rollout_and_update_only_and_are_not_saved():
    """``set_training_extractors`` (what ``train.compile`` installs) replaces the extractors in
    ``extract_features`` (rollout and update), never in actor-only execution, adds no
    parameter and no state-dict key, and gives the same values as the plain modules."""
    policy = _model(STTransformer).policy
    obs = _obs_batch()
    tensors, _ = policy.obs_to_tensor(obs)
    keys = set(policy.state_dict())
    calls = []

    def twin(module):
        def run(x):
            calls.append(type(module).__name__)
            return module(x)
        return run

    with torch.no_grad():
        before = policy.evaluate_actions(tensors, torch.zeros(8, 2))
        mean_before = _mean(policy, obs)
        policy.set_training_extractors({id(m): twin(m) for m in (policy.pi_features_extractor,
                                                                  policy.vf_features_extractor)})
        after = policy.evaluate_actions(tensors, torch.zeros(8, 2))
        assert calls == ["STTransformer", "GlobalMLPExtractor"]
        mean_after = _mean(policy, obs)  # the actor-only path keeps the plain module
    assert calls == ["STTransformer", "GlobalMLPExtractor"]
    for a, b in zip(before, after):
        torch.testing.assert_close(a, b)
    np.testing.assert_array_equal(mean_before, mean_after)
    assert set(policy.state_dict()) == keys


def test_a_failing_compile_falls_back_once_and_real_errors_propagate(capsys):
    from mrsan.marl.compiled import _FallbackOnFailure

    plain = torch.nn.Linear(3, 2)

    def broken(x):
        raise RuntimeError("inductor: no C++ compiler\nlong trace")

    guard = _FallbackOnFailure(plain, broken)
    x = torch.ones(4, 3)
    torch.testing.assert_close(guard(x), plain(x))
    torch.testing.assert_close(guard(x), plain(x))  # stays on the plain module
    err = capsys.readouterr().err
    assert err.count("torch.compile failed for Linear (RuntimeError: inductor: no C++ compiler)") == 1
    with pytest.raises(RuntimeError, match="mat1 and mat2"):  # an error of the input itself
        _FallbackOnFailure(plain, broken)(torch.ones(4, 5))


@pytest.mark.parametrize("actor_cls, centralized, critic_local, compiled", [
    (STTransformer, True, None, ["STTransformer"]), (STTransformer, False, None, ["STTransformer", "STTransformer"]),
    (STTransformer, True, "st_transformer", ["STTransformer", "GlobalMLPExtractor"]),
    (SRNN, True, None, []), (MLPExtractor, True, None, [])])
def test_compile_chooses_the_extractors_that_gain(actor_cls, centralized, critic_local, compiled):
    """``train.compile`` compiles only extractors with a ``compile_pays`` class in them (torch.compile
    is lazy: nothing is compiled here); a critic with its own ST-transformer is compiled whole."""
    from mrsan.marl.compiled import compile_extractors

    policy = _model(actor_cls, centralized=centralized, critic_local=critic_local).policy
    assert compile_extractors(policy) == compiled
    assert len(policy.__dict__.get("_training_extractors") or {}) == len(compiled)


# --- the critic reading the actor's view features (issue 29) ------------------------------

def test_critic_reading_the_actors_features_uses_them_detached_and_owns_no_view_extractor():
    policy = _model(STTransformer, reads_actor=True).policy
    assert isinstance(policy.vf_features_extractor, GlobalMLPExtractor) and policy.vf_features_extractor.local is None
    # its value MLP reads the joint-state features and the actor's
    assert policy.mlp_extractor.value_net[0].in_features == 48 + 32
    obs = _obs_batch()
    with torch.no_grad():  # the value depends on the actor's extractor (a local key changes it) ...
        other = _obs_batch(seed=2)
        local_changed = {k: (obs[k] if k == GLOBAL_KEY else other[k]) for k in obs}
        assert (policy.predict_values(local_changed) != policy.predict_values(obs)).any()
        values, _, _ = policy.evaluate_actions(obs, torch.zeros(8, 2))
        torch.testing.assert_close(values, policy.predict_values(obs), rtol=0, atol=0)
        _, rollout_values, _ = policy(obs, deterministic=True)
        torch.testing.assert_close(rollout_values, values, rtol=0, atol=0)
    # ... but no value gradient reaches the actor, and the actor's and critic's parameters stay apart
    policy.zero_grad(set_to_none=True)
    values, _, _ = policy.evaluate_actions(obs, torch.zeros(8, 2))
    values.sum().backward()
    assert all(p.grad is None for p in policy.actor_parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in policy.critic_parameters())
    actor = {id(p) for p in policy.actor_parameters()}
    critic = {id(p) for p in policy.critic_parameters()}
    assert actor.isdisjoint(critic) and actor | critic == {id(p) for p in policy.parameters()}


def test_critic_reading_the_actors_features_trains_saves_and_loads(tmp_path):
    model = _model(STTransformer, reads_actor=True)
    model.learn(64)
    obs = _obs_batch()
    with torch.no_grad():
        act, val = model.policy.actor_forward(obs), model.policy.predict_values(obs)
    model.policy.save(str(tmp_path / "policy.pt"))
    alone = MAPPOPolicy.load(str(tmp_path / "policy.pt"), device="cpu")
    assert alone.critic_reads_actor_features
    with torch.no_grad():
        torch.testing.assert_close(alone.actor_forward(obs), act, rtol=0, atol=0)
        torch.testing.assert_close(alone.predict_values(obs), val, rtol=0, atol=0)


def test_critic_reading_the_actors_features_needs_a_centralized_critic():
    with pytest.raises(ValueError, match="centralized_critic"):
        _model(STTransformer, centralized=False, reads_actor=True)
