"""Training configs: the ``model``, ``ppo`` and ``train`` sections of an experiment YAML.

Two named PPO presets, both defined here and nowhere else (``ppo: {preset: NAME}``, then any
key of the section overrides the preset):

* ``default`` — the settings chosen with ``mrsan bench learn`` (README, "Interpretations"):
  8 mini-batches per epoch, lr 2.5e-4 and MAPPO's active masks for parked robots; the rest
  as the paper (separate actor/critic gradient clipping is available, ``separate_grad_clip``,
  and was worse on S1).
* ``paper`` — the paper's MAPPO settings (SPEC §6, §V-A) exactly: lr 5e-4 for actor and
  critic, 5 PPO epochs, one full-batch mini-batch per update, clip 0.2, entropy 0.01,
  output-layer gain 0.01, γ 0.99, GAE λ 0.95, SB3's joint gradient clipping, no masks.

The method name picks the model: a ``model`` key the experiment does not give is taken from
its method's architecture in :mod:`mrsan.table1_definition` (``samarl``: ST-transformer and a
centralized critic; ``samarl-ppo``: ST-transformer, local critic; ``samarl-srnn``: SRNN,
centralized critic), then from :class:`ModelConfig`'s defaults; explicit keys win.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from mrsan.experiment import Experiment
from mrsan.table1_definition import ENV_STEPS, with_method_model
from mrsan.typed_config import ConfigError, from_mapping


@dataclass(frozen=True)
class ModelConfig:
    extractor: Literal["st_transformer", "srnn", "mlp"] = "st_transformer"
    extractor_kwargs: dict[str, Any] = field(default_factory=dict)
    centralized_critic: bool = True
    critic_kwargs: dict[str, Any] = field(default_factory=dict)
    pi_layers: tuple[int, ...] = (64,)
    vf_layers: tuple[int, ...] = (64,)
    log_std_init: float = -0.5
    # the Gaussian mean of the waypoint: "disc" (bounded to the unit disc, direction kept;
    # README "Interpretations") or "linear" (SB3's: the head's output, unbounded)
    action_mean: Literal["linear", "disc"] = "disc"


@dataclass(frozen=True)
class PPOConfig:
    """The PPO/MAPPO update. Field defaults are the ``default`` preset."""

    learning_rate: float = 2.5e-4     # actor and critic (the paper: 5e-4, with one mini-batch)
    lr_schedule: Literal["constant", "linear"] = "constant"  # linear: to 0 at the budget's end
    n_steps: int = 32             # decisions per vec-env index per rollout (× copies × N robots)
    n_epochs: int = 5
    minibatches: int = 8          # mini-batches per epoch (the paper: 1, one full batch)
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    separate_grad_clip: bool = False  # clip actor and critic gradient norms separately (MAPPO)
    active_masks: bool = True         # parked robots' samples leave the policy/entropy terms
    gae_lambda: float = 0.95
    normalize_advantage: bool = True
    # per-decision discount: gamma ** decision_interval in macro mode (semi-MDP)
    semi_mdp_discount: bool = True
    # env steps at the start during which only the critic trains (the actor is kept as it is;
    # for a run whose actor starts from another policy, train.init_actor_from)
    critic_warmup_env_steps: int = 0
    # stop an update's epochs early once a mini-batch's approximate KL exceeds 1.5 × this
    # (SB3's ``target_kl``); None: every epoch runs
    target_kl: float | None = None
    # weight of a behaviour-cloning term in every PPO mini-batch: the squared error of the
    # actor's mean against train.imitate's demonstrations (and DAgger labels), so that PPO
    # improves the cloned actor without leaving its demonstrator's behaviour (needs
    # train.imitate; mrsan/marl/imitation.py); 0: off, PPO alone
    bc_coef: float = 0.0
    # MAPPO's value normalisation: the critic learns returns standardised by their running mean
    # and variance (mrsan/marl/mappo.py, ValueNorm); off: it learns the returns as they are
    value_norm: bool = False

    def validate(self) -> None:
        if self.n_steps < 2:
            raise ConfigError(f"n_steps={self.n_steps} must be >= 2")
        if self.minibatches < 1:
            raise ConfigError(f"minibatches={self.minibatches} must be >= 1")
        if self.n_epochs < 1:
            raise ConfigError(f"n_epochs={self.n_epochs} must be >= 1")
        if self.critic_warmup_env_steps < 0:
            raise ConfigError(f"critic_warmup_env_steps={self.critic_warmup_env_steps} must be >= 0")
        if self.target_kl is not None and not self.target_kl > 0:
            raise ConfigError(f"target_kl={self.target_kl} must be > 0 (or null: no early stop)")
        if not self.learning_rate > 0:
            raise ConfigError(f"learning_rate={self.learning_rate} must be > 0")
        if not self.bc_coef >= 0:
            raise ConfigError(f"bc_coef={self.bc_coef} must be >= 0 (0: no behaviour-cloning term)")


#: Named presets: keys that differ from the dataclass defaults (which are ``default``).
PPO_PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {"learning_rate": 5e-4, "minibatches": 1, "active_masks": False},
}


def ppo_config(section: dict[str, Any] | None, prefix: str = "ppo.") -> PPOConfig:
    """Validate a ``ppo`` section: its ``preset`` (default ``default``) first, then its keys."""
    data = dict(section or {})
    preset = data.pop("preset", "default")
    if preset not in PPO_PRESETS:
        raise ConfigError(f"{prefix}preset={preset!r} is not known; choose one of {sorted(PPO_PRESETS)}")
    return from_mapping(PPOConfig, PPO_PRESETS[preset] | data, prefix)


#: step-size schedules of behaviour cloning (``train.imitate_lr_schedule``)
IMITATE_LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    env_steps: int = ENV_STEPS     # budget in environment steps (one Δt of the whole team); the
                                   # default is Table I's 5e5 per stage (mrsan/table1_definition.py;
                                   # the paper's 1e7 does not fit a 2-core machine)
    num_copies: int = 16           # env copies; the SB3 vec env has num_copies × N entries
                                   # (more copies amortize the per-call cost of the actor)
    num_cpus: int = 1
    vec_backend: Literal["supersuit", "native"] = "supersuit"
    seed: int = 0
    torch_threads: int = 1
    eval_every_env_steps: int = 50_000
    eval_episodes: int = 64
    checkpoint_minutes: float = 5.0
    normalize_reward: bool = True
    progress_bar: bool = True
    compile: bool = False          # torch.compile the ST-transformer for rollout and update:
                                   # ~1.3x faster after minutes of compiling per new shape
                                   # (mrsan/marl/compiled.py; same results up to rounding)
    init_actor_from: str | None = None  # a policy checkpoint whose actor starts this run (the
                                   # critic starts fresh; mrsan/marl/warm_start.py), e.g. a curriculum
    keep_best: bool = True         # keep the policy of the best validation point in best/
                                   # (success, then per-robot goal rate; ties go to the later)
    imitate: str | None = None     # a registry method (e.g. scripted-macro) whose decisions pretrain
                                   # the actor by behaviour cloning before PPO (fresh runs only;
                                   # mrsan/marl/imitation.py)
    imitate_episodes: int = 300    # demonstration episodes (training cases)
    imitate_epochs: int = 5        # passes of behaviour cloning over the demonstrations
    imitate_lr: float = 1e-3       # Adam step size of behaviour cloning
    imitate_log_std: float | None = -1.2  # the policy's log-std after cloning (PPO's exploration)
    imitate_dagger: int = 0        # DAgger rounds after cloning (each: imitate_episodes cases driven
                                   # by the actor, labelled by the demonstrator, then a refit)
    imitate_keep_best: bool = False  # measure every clone (the first and each refit) on
                                   # imitate_episodes fresh training cases and keep the best one
                                   # (success; ties go to the later): a refit can halve a clone
    imitate_lr_schedule: str = "constant"  # behaviour cloning's step size over each fit:
                                   # constant, or cosine (decays to 0 by the fit's last step)

    def validate(self) -> None:
        for key in ("env_steps", "num_copies", "num_cpus", "torch_threads", "eval_every_env_steps"):
            if getattr(self, key) < 1:
                raise ConfigError(f"{key}={getattr(self, key)} must be >= 1")
        if self.eval_episodes < 0:
            raise ConfigError(f"eval_episodes={self.eval_episodes} must be >= 0")
        if self.imitate is not None:
            if self.imitate_dagger < 0:
                raise ConfigError(f"imitate_dagger={self.imitate_dagger} must be >= 0")
            for key in ("imitate_episodes", "imitate_epochs"):
                if getattr(self, key) < 1:
                    raise ConfigError(f"{key}={getattr(self, key)} must be >= 1 with imitate={self.imitate!r}")
            if not self.imitate_lr > 0:
                raise ConfigError(f"imitate_lr={self.imitate_lr} must be > 0")
        if self.imitate_lr_schedule not in IMITATE_LR_SCHEDULES:
            raise ConfigError(f"imitate_lr_schedule={self.imitate_lr_schedule!r} is not one of "
                              f"{', '.join(IMITATE_LR_SCHEDULES)}")


#: Keys added after run folders were first written, with the value such a run used: a saved
#: ``config.yaml`` without the key is read with it (so resuming or reading back old runs works).
ADDED_KEYS: dict[str, dict[str, Any]] = {"model": {"action_mean": "linear"},
                                          "train": {"init_actor_from": None, "imitate": None, "imitate_episodes": 300,
                                                    "imitate_epochs": 5, "imitate_lr": 1e-3, "imitate_log_std": -1.2,
                                                    "imitate_dagger": 0, "imitate_keep_best": False,
                                                    "imitate_lr_schedule": "constant"},
                                          "ppo": {"critic_warmup_env_steps": 0, "target_kl": None, "bc_coef": 0.0,
                                                  "value_norm": False}}


def with_added_keys(saved: dict[str, Any]) -> dict[str, Any]:
    """A saved resolved config, completed with ``ADDED_KEYS`` where it predates them."""
    out = dict(saved)
    for section, keys in ADDED_KEYS.items():
        if isinstance(out.get(section), dict):
            out[section] = keys | out[section]
    return out


@dataclass(frozen=True)
class LearnedMethod:
    model: ModelConfig
    ppo: PPOConfig
    train: TrainConfig


#: ``model.critic_kwargs.local_extractor`` value by which the centralized critic reads the
#: actor's view features (detached) instead of an extractor of its own over the same view
CRITIC_READS_ACTOR = "actor"


def _check_critic_kwargs(model: ModelConfig) -> None:
    critic = model.critic_kwargs
    if critic.get("local_extractor") != CRITIC_READS_ACTOR:
        return
    if not model.centralized_critic:
        raise ConfigError(f"model.critic_kwargs.local_extractor={CRITIC_READS_ACTOR!r} needs model.centralized_critic: "
                          "true (a local critic would read nothing but the actor's detached features)")
    if critic.get("local_extractor_kwargs"):
        raise ConfigError(f"model.critic_kwargs.local_extractor_kwargs={critic['local_extractor_kwargs']!r} cannot go "
                          f"with local_extractor={CRITIC_READS_ACTOR!r} (the critic reuses the actor's extractor as it "
                          "is); drop it")


def learned_method(exp: Experiment) -> LearnedMethod:
    method = LearnedMethod(exp.parse("model", lambda s: from_mapping(ModelConfig, with_method_model(exp.method, s),
                                                                     "model.")),
                           exp.parse("ppo", ppo_config),
                           exp.parse("train", lambda s: from_mapping(TrainConfig, s, "train.")))
    _check_critic_kwargs(method.model)
    if method.ppo.bc_coef > 0 and not method.train.imitate:
        raise ConfigError(f"{exp.path}: ppo.bc_coef={method.ppo.bc_coef} needs demonstrations; set train.imitate "
                          "(e.g. scripted-macro) or ppo.bc_coef: 0")
    return method
