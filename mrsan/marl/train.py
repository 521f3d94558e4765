"""Training a learned method (SAMARL, SAMARL-PPO, SAMARL-SRNN, …) with SB3 PPO / MAPPO.

``train(experiment, out_dir)`` builds the shared-policy vec env, the MAPPO policy and the
callbacks, then runs PPO until the budget in **environment steps** is spent. Running it
again on the same ``out_dir`` resumes from the last checkpoint (model, optimizer,
VecNormalize statistics, counters) and the curve continues. The run folder keeps the
resolved config, the git hash and the command line of every segment.

Layout of a run folder (the layout every trainer writes, CADRL's too: :mod:`mrsan.run_folder`)::

    config.yaml          resolved experiment (env + model + ppo + train)
    run.json             method, git hash, command line of each segment, budget
    curve.csv            validation curve (env steps, agent steps, success, return …)
    checkpoints/last.zip, last_vecnormalize.pkl, last_state.json
    sb3/segment_K/       SB3 CSV + TensorBoard logs of segment K
    final/model.zip, vecnormalize.pkl   when the budget is reached (full SB3 state)
    final/policy.zip, policy.json       the deployable policy + metadata (what eval loads)
    best/policy.zip, policy.json        the policy of the best validation point (train.keep_best;
                                        its metadata holds that point's validation numbers)
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from mrsan.experiment import Experiment
from mrsan.marl.callbacks import (BestPolicyKeeper, CheckpointCallback, EnvStepCallback, ProgressBarCallback,
                                  TrainingState, ValidationCallback)
from mrsan.marl.mappo import MAPPO, TrainingDiverged
from mrsan.marl.checkpoint import POLICY_FILE, export_policy
from mrsan.marl.compiled import compile_extractors
from mrsan.marl.policies import MAPPOPolicy
from mrsan.marl.train_config import CRITIC_READS_ACTOR, LearnedMethod, PPOConfig, TrainConfig, learned_method, with_added_keys
from mrsan.env.validation import validation_seeds
from mrsan.marl.vec_factory import make_vec_env
from mrsan.marl.warm_start import init_actor_from
from mrsan.models import get_extractor_class
from mrsan.run_folder import (CurveWriter, RunFolder, finish_run, jsonable, record_segment,
                              refuse_other_run)
from mrsan.run_info import provenance, write_atomic, write_json
from mrsan.typed_config import ConfigError, from_mapping, to_dict

NORM_OBS = False  # extractors scale their own inputs; VecNormalize handles returns only


def policy_kwargs(method: LearnedMethod) -> dict:
    """MAPPOPolicy kwargs: the actor's extractor, and the critic's only when configured
    (the policy defaults to an MLP on ``global`` when centralized, else a copy of the actor's
    extractor class on the local observation)."""
    m = method.model
    kwargs = dict(features_extractor_class=get_extractor_class(m.extractor),
                  features_extractor_kwargs=dict(m.extractor_kwargs),
                  centralized_critic=m.centralized_critic,
                  net_arch=dict(pi=list(m.pi_layers), vf=list(m.vf_layers)),
                  log_std_init=m.log_std_init,
                  action_mean=m.action_mean,
                  # one multi-tensor Adam step instead of a Python loop over ~100 small tensors
                  optimizer_kwargs=dict(foreach=True))
    critic = dict(m.critic_kwargs)
    if critic.get("local_extractor") == CRITIC_READS_ACTOR:  # the actor's view features, not a second extractor
        del critic["local_extractor"]
        critic.pop("local_extractor_kwargs", None)  # empty (train_config refuses any other)
        kwargs["critic_reads_actor_features"] = True
    if critic:
        kwargs["critic_extractor_kwargs"] = critic
    return kwargs


def learning_rate_schedule(pc: PPOConfig):
    """SB3 learning rate: a constant, or linear from ``learning_rate`` to 0 over the budget
    (SB3's progress_remaining goes 1 -> 0 over each ``learn`` call; the trainer's calls span
    the rest of the budget)."""
    if pc.lr_schedule == "constant":
        return pc.learning_rate
    lr = float(pc.learning_rate)
    return lambda progress_remaining: lr * max(progress_remaining, 0.0)


def decision_gamma(exp: Experiment, method: LearnedMethod) -> float:
    """Per-decision discount: a macro-action spans T steps of γ each (semi-MDP)."""
    T = exp.env.steps_per_decision if method.ppo.semi_mdp_discount else 1
    return exp.env.gamma ** T


def resolved_config(exp: Experiment, method: LearnedMethod) -> dict:
    return {"name": exp.name, "method": exp.method, "env": to_dict(exp.env), "model": to_dict(method.model),
            "ppo": to_dict(method.ppo), "train": to_dict(method.train)}


class _Run(RunFolder):
    """Paths of one run folder (:class:`mrsan.run_folder.RunFolder`) and of its SB3 checkpoint."""

    def __init__(self, out: Path):
        super().__init__(out)
        self.model = self.ckpt / "last.zip"
        self.vecnorm = self.ckpt / "last_vecnormalize.pkl"
        self.demonstrations = self.ckpt / "demonstrations.npz"  # ppo.bc_coef's data, for resuming

    def has_checkpoint(self) -> bool:
        return self.model.exists() and self.state.exists()


#: ``train`` keys that may change between segments of one run (the budget is extended by
#: rerunning with a larger ``--env-steps``; the bar is cosmetic; compiling changes speed only).
RESUMABLE_TRAIN_CHANGES = ("env_steps", "progress_bar", "compile", "keep_best")


def check_run_folder(run: _Run, resolved: dict, resuming: bool) -> None:
    """Refuse to write into a folder that holds another run (never destroy a finished run).

    A folder with a resumable checkpoint continues only with the same env, model, ppo and
    train settings (the budget may grow); a folder with run files but no checkpoint is
    refused outright.
    """
    if not resuming:
        refuse_other_run(run)
        return
    saved = with_added_keys(yaml.safe_load(run.config.read_text())) if run.config.exists() else {}
    changed = [f"{k}" for k in ("env", "model", "ppo") if saved.get(k) != resolved[k]]
    saved_train = {k: v for k, v in (saved.get("train") or {}).items() if k not in RESUMABLE_TRAIN_CHANGES}
    new_train = {k: v for k, v in resolved["train"].items() if k not in RESUMABLE_TRAIN_CHANGES}
    changed += [f"train.{k}" for k in sorted(set(saved_train) | set(new_train))
                if saved_train.get(k) != new_train.get(k)]
    if changed:
        raise ConfigError(f"{run.out} holds a run with other settings ({', '.join(changed)} differ); "
                          "resume it with its own config (only --env-steps may grow) or choose another --out")


def _save_checkpoint(run: _Run, model: MAPPO, venv: VecNormalize, state: TrainingState) -> None:
    run.ckpt.mkdir(parents=True, exist_ok=True)
    tmp_model = run.ckpt / ".last.tmp.zip"
    model.save(tmp_model)
    tmp_vn = run.ckpt / ".last_vecnormalize.tmp.pkl"
    venv.save(tmp_vn)
    tmp_model.replace(run.model)
    tmp_vn.replace(run.vecnorm)
    state.save(run.state)  # last: a state file always describes a complete model + stats pair


def train(exp: Experiment, out_dir: str | Path, *, env_steps: int | None = None, seed: int | None = None,
          progress_bar: bool | None = None) -> Path:
    """Train (or resume) ``exp`` into ``out_dir``; returns the folder. See module docstring."""
    method = _with_overrides(learned_method(exp), env_steps=env_steps, seed=seed)
    tc = method.train
    run = _Run(Path(out_dir))
    resolved = resolved_config(exp, method)
    resuming = _open_run_folder(run, resolved)
    torch.set_num_threads(tc.torch_threads)
    state = TrainingState.load(run.state) if resuming else TrainingState()
    state.segments += 1

    # 1. build: the vec env and the model, fresh or from the checkpoint
    venv = make_vec_env(exp.env, tc.num_copies, tc.num_cpus, tc.vec_backend)
    venv.seed(tc.seed + 7919 * (state.segments - 1))  # every segment draws new training cases
    venv, model = _load_model(run, venv, method.ppo.value_norm) if resuming else _build_model(exp, method, venv)
    warm_start = None if resuming else _warm_start(model, tc, resolved)
    imitation, demonstrations = (None, None) if resuming else _imitate(model, exp, tc)
    if method.ppo.bc_coef > 0:
        if demonstrations is None and not run.demonstrations.exists():  # e.g. a run carried to another machine
            demonstrations = _regenerate_demonstrations(run, exp, method, resolved)
        _keep_demonstrations(run, model, demonstrations, tc.seed + state.segments)
    compiled = compile_extractors(model.policy, tc.torch_threads) if tc.compile else []
    if compiled:
        print(f"train.compile: {', '.join(compiled)} compiled for rollout and update "
              "(the first of each takes longer)", flush=True)
    if resuming:
        print(f"resuming {run.out} from {state.env_steps:,} env steps (segment {state.segments})", flush=True)
    model.set_logger(configure(str(run.out / "sb3" / f"segment_{state.segments}"), ["csv", "tensorboard"]))
    info = _record_segment(run, exp, tc, state, warm_start, imitation)

    # 2. the callbacks: env-step counter, validation curve (+ best policy), checkpoints, bar
    curve = CurveWriter(run.curve, keep_until_env_steps=state.env_steps if resuming else None)
    seeds = validation_seeds(exp.env, tc.eval_episodes)
    save = lambda: _save_checkpoint(run, model, venv, state)  # noqa: E731
    policy_meta = _policy_metadata(exp, resolved, tc, state, info.get("init_actor_from"),
                                   imitation_summary(info.get("imitation")))
    keeper = _best_policy_keeper(run, model, state, save, policy_meta, resuming) if tc.keep_best else None
    val_cb = ValidationCallback(state, exp.env, seeds, tc.eval_every_env_steps, curve, exp.env.num_robots,
                                on_row=keeper)
    bar = ProgressBarCallback(state, tc.env_steps, tc.progress_bar if progress_bar is None else progress_bar)
    callbacks = CallbackList([EnvStepCallback(state, tc.num_copies, exp.env.num_robots), val_cb,
                              CheckpointCallback(state, save, tc.checkpoint_minutes), bar])

    # 3. run: PPO until the budget of env steps is spent; any exit keeps a resumable checkpoint
    pc = method.ppo
    env_steps_per_rollout = pc.n_steps * tc.num_copies * exp.env.steps_per_decision
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        while state.env_steps < tc.env_steps:
            rollouts = max(1, math.ceil((tc.env_steps - state.env_steps) / env_steps_per_rollout))
            model.learn(rollouts * pc.n_steps * venv.num_envs, callback=callbacks, reset_num_timesteps=False)
            state.updates = model._n_updates // max(pc.n_epochs, 1)
        if len(seeds) and (not curve_has(run.curve, state.env_steps)):
            val_cb.evaluate_now()
        save()
    except KeyboardInterrupt:
        save()
        print(f"interrupted at {state.env_steps} env steps; checkpoint saved, rerun the same command to resume")
        raise
    except TrainingDiverged as err:  # the diverged model is not saved: the last good checkpoint stays
        kept = (f"the last good checkpoint {run.model} ({TrainingState.load(run.state).env_steps:,} env steps) "
                "is kept" if run.has_checkpoint() else "no checkpoint had been written yet")
        raise TrainingDiverged(f"{err}; {kept}") from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
        venv.close()

    # 4. export: the final model and policy, the best policy's provenance, the run summary
    _export(run, model, state, exp, policy_meta, keeper is not None)
    return run.out


def _with_overrides(method: LearnedMethod, **overrides: int | None) -> LearnedMethod:
    """The method with the command line's ``--env-steps`` / ``--seed`` (when given) in ``train``."""
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return method
    return LearnedMethod(method.model, method.ppo, from_mapping(TrainConfig, to_dict(method.train) | given, "train."))


def _open_run_folder(run: _Run, resolved: dict) -> bool:
    """Create or check the run folder and write the resolved config; True when resuming."""
    run.out.mkdir(parents=True, exist_ok=True)
    resuming = run.has_checkpoint()
    check_run_folder(run, resolved, resuming)
    run.remove_stale_temporaries()
    write_atomic(run.config, yaml.safe_dump(resolved, sort_keys=False))
    return resuming


def _build_model(exp: Experiment, method: LearnedMethod, venv) -> tuple[VecNormalize, MAPPO]:
    """A fresh MAPPO model on the vec env, wrapped in a fresh VecNormalize."""
    pc, tc = method.ppo, method.train
    gamma = decision_gamma(exp, method)
    venv = VecNormalize(venv, norm_obs=NORM_OBS, norm_reward=tc.normalize_reward, gamma=gamma)
    batch = pc.n_steps * venv.num_envs
    warmup_updates = math.ceil(pc.critic_warmup_env_steps / (pc.n_steps * tc.num_copies * exp.env.steps_per_decision))
    model = MAPPO(MAPPOPolicy, venv, learning_rate=learning_rate_schedule(pc), n_steps=pc.n_steps,
                  batch_size=math.ceil(batch / pc.minibatches), n_epochs=pc.n_epochs,
                  gamma=gamma, gae_lambda=pc.gae_lambda, clip_range=pc.clip_range,
                  ent_coef=pc.ent_coef, vf_coef=pc.vf_coef, max_grad_norm=pc.max_grad_norm,
                  normalize_advantage=pc.normalize_advantage, policy_kwargs=policy_kwargs(method),
                  seed=tc.seed, device="cpu", verbose=0, active_masks=pc.active_masks,
                  separate_grad_clip=pc.separate_grad_clip, target_kl=pc.target_kl,
                  num_robots=exp.env.num_robots,
                  critic_warmup_updates=warmup_updates, num_humans=exp.env.num_humans, bc_coef=pc.bc_coef,
                  value_norm=pc.value_norm)
    return venv, model


def _load_model(run: _Run, venv, value_norm: bool) -> tuple[VecNormalize, MAPPO]:
    """The checkpointed model and VecNormalize statistics on a new vec env.

    ``value_norm`` is the run's ``ppo.value_norm``: a checkpoint whose value normaliser did not
    come back (SB3 drops a key it cannot unpickle with only a warning) would otherwise resume
    with its critic's standardised outputs read as returns."""
    venv = VecNormalize.load(str(run.vecnorm), venv)
    venv.training = True
    model = MAPPO.load(run.model, env=venv, device="cpu")
    if (getattr(model, "value_normalizer", None) is not None) != bool(value_norm):
        raise ConfigError(f"{run.model}: the checkpoint {'has no' if value_norm else 'has a'} value normaliser but the "
                          f"run's ppo.value_norm is {bool(value_norm)}; resume with the config it was trained with")
    return venv, model


def _warm_start(model: MAPPO, tc: TrainConfig, resolved: dict) -> dict | None:
    """Copy ``train.init_actor_from``'s actor into a fresh model (None when not configured)."""
    if not tc.init_actor_from:
        return None
    warm = init_actor_from(model.policy, tc.init_actor_from, resolved["model"])
    print(f"train.init_actor_from: actor ({warm['tensors']} tensors) from {warm['source']} "
          f"({warm['source_env_steps']} env steps); the critic starts fresh", flush=True)
    return warm


def _regenerate_demonstrations(run: _Run, exp: Experiment, method: LearnedMethod, resolved: dict) -> dict:
    """The demonstrations of a resumed run whose file is missing (they are not committed: ~10^5
    decisions), made again as at the run's start: the same initial actor (the seed), warm start,
    cases and DAgger rounds give the same data, which is checked against the run's record."""
    tc = method.train
    recorded = (json.loads(run.run_json.read_text()) if run.run_json.exists() else {}).get("imitation") or {}
    print(f"{run.demonstrations} is missing: making the run's demonstrations again from its seed "
          f"({tc.imitate}, {tc.imitate_episodes} cases, {tc.imitate_dagger} DAgger rounds)", flush=True)
    venv, fresh = _build_model(exp, method, make_vec_env(exp.env, tc.num_copies, 1, "native"))
    _warm_start(fresh, tc, resolved)
    record, data = _imitate(fresh, exp, tc)
    venv.close()
    for key in ("samples", "mse_after"):
        if key in recorded and recorded[key] != record[key]:
            raise ConfigError(f"{run.out}: the demonstrations made again differ from the run's ({key} "
                              f"{record[key]} != {recorded[key]} in run.json); restore {run.demonstrations} "
                              "or train afresh into a new --out")
    return data


def _keep_demonstrations(run: _Run, model: MAPPO, data: dict | None, seed: int) -> None:
    """Give ``ppo.bc_coef``'s demonstrations to the model: this segment's (also written to the run
    folder) or, when resuming, the run folder's."""
    if data is None:
        with np.load(run.demonstrations) as f:
            data = {"obs": {k[4:]: f[k] for k in f.files if k.startswith("obs_")}, "actions": f["actions"]}
    else:
        run.ckpt.mkdir(parents=True, exist_ok=True)
        tmp = run.ckpt / ".demonstrations.tmp.npz"
        np.savez_compressed(tmp, actions=data["actions"], **{f"obs_{k}": v for k, v in data["obs"].items()})
        tmp.replace(run.demonstrations)
    model.set_demonstrations(data, seed=seed)


def _imitate(model: MAPPO, exp: Experiment, tc: TrainConfig) -> tuple[dict | None, dict | None]:
    """``train.imitate``: behaviour cloning of the actor on a demonstrator; its record and the
    demonstrations it fitted (None, None when not configured).

    Each DAgger round's rollout also measures the clone that drove it; with
    ``train.imitate_keep_best`` one more rollout measures the last refit, and the actor keeps
    the clone that solved most of its cases (its labels join the demonstrations all the same)."""
    if not tc.imitate:
        return None, None
    from mrsan.marl.imitation import behaviour_clone, collect_demonstrations, demonstration_seeds, merge

    def fit_on(data: dict, k: int) -> dict:
        return behaviour_clone(model.policy, data, epochs=tc.imitate_epochs, learning_rate=tc.imitate_lr,
                               log_std=tc.imitate_log_std, seed=tc.seed + k, lr_schedule=tc.imitate_lr_schedule)

    n = tc.imitate_episodes
    rollouts = tc.imitate_dagger + int(tc.imitate_keep_best)
    seeds = demonstration_seeds(tc.seed, n * (1 + rollouts))
    start = time.perf_counter()
    data = collect_demonstrations(exp.env, tc.imitate, seeds[:n])
    collect_s = time.perf_counter() - start
    fit = fit_on(data, 0)
    record = {"demonstrator": tc.imitate, "episodes": data["episodes"],
              "demonstrator_success_rate": round(data["success_rate"], 4),
              "collect_wall_s": round(collect_s, 1), **fit, "dagger": []}
    print(f"train.imitate: actor cloned from {tc.imitate} on {data['episodes']} training cases "
          f"({fit['samples']} decisions, demonstrator success {100 * data['success_rate']:.1f} %): "
          f"mse {fit['mse_before']:.4f} -> {fit['mse_after']:.4f} in {fit['wall_s']:.0f} s", flush=True)
    best: tuple[float, int, dict] | None = None  # (success, clone index, policy state)
    for k in range(1, rollouts + 1):  # DAgger: the actor drives, the demonstrator labels
        t0 = time.perf_counter()
        visited = collect_demonstrations(exp.env, tc.imitate, seeds[k * n:(k + 1) * n], actor=model.policy)
        success = visited["success_rate"]
        print(f"train.imitate: clone {k - 1} solved {100 * success:.1f} % of {n} fresh training cases", flush=True)
        if tc.imitate_keep_best and (best is None or success >= best[0]):
            best = (success, k - 1, {key: v.detach().clone() for key, v in model.policy.state_dict().items()})
        data = merge(data, visited)
        if k > tc.imitate_dagger:  # the measuring rollout of keep_best: no refit after it
            record["last_clone_success_rate"] = round(success, 4)
            break
        fit = fit_on(data, k)
        record["dagger"].append({"round": k, "actor_success_rate": round(success, 4),
                                 "samples": fit["samples"], "mse_after": fit["mse_after"],
                                 "wall_s": round(time.perf_counter() - t0, 1)})
        print(f"train.imitate: DAgger round {k}: refitted on {fit['samples']} decisions, "
              f"mse {fit['mse_after']:.4f}", flush=True)
    if best is not None:
        model.policy.load_state_dict(best[2])
        record["kept_clone"] = {"index": best[1], "success_rate": round(best[0], 4)}
        print(f"train.imitate: keeping clone {best[1]} ({100 * best[0]:.1f} % of its cases; "
              f"0 = the first fit, k = after DAgger round k)", flush=True)
    record["phase_wall_s"] = round(time.perf_counter() - start, 1)  # collecting, fitting, DAgger, measuring
    return record, data


def _record_segment(run: _Run, exp: Experiment, tc: TrainConfig, state: TrainingState, warm_start: dict | None,
                    imitation: dict | None = None) -> dict:
    """Append this segment's provenance (git hash, command line, start) to run.json."""
    return record_segment(run, exp, budget_env_steps=tc.env_steps, start_env_steps=state.env_steps,
                          init_actor_from=warm_start, imitation=imitation)


def _policy_metadata(exp: Experiment, resolved: dict, tc: TrainConfig, state: TrainingState, started_from: dict | None,
                     cloned: dict | None = None):
    """A function giving an exported policy's metadata at the current env steps (``wall_s``: PPO's
    training; a clone phase before it is ``imitation``'s, :func:`imitation_summary`)."""
    def meta() -> dict:
        return dict(method=exp.method, name=exp.name, env=resolved["env"], model=resolved["model"],
                    seed=tc.seed, env_steps=state.env_steps, agent_steps=state.env_steps * exp.env.num_robots,
                    wall_s=round(state.wall_s, 1), git=provenance()["git"],
                    **({"init_actor_from": started_from} if started_from else {}),
                    **({"imitation": cloned} if cloned else {}))
    return meta


def imitation_summary(record: dict | None) -> dict | None:
    """What a policy's metadata keeps of the clone phase it started from (run.json's ``imitation``):
    the demonstrator, its cases, the DAgger rounds, the clone kept and the phase's wall seconds
    (``phase_wall_s``; a record written before it existed: its collecting, fitting and DAgger
    rounds, without keep_best's measuring rollout, marked ``wall_s_partial``)."""
    if not record:
        return None
    rounds = record.get("dagger") or []
    wall = record.get("phase_wall_s")
    partial = wall is None
    if partial:
        wall = sum(float(x or 0) for x in (record.get("collect_wall_s"), record.get("wall_s"),
                                           *(r.get("wall_s") for r in rounds)))
    return {"demonstrator": record.get("demonstrator"), "episodes": record.get("episodes"),
            "dagger_rounds": len(rounds), "kept_clone": record.get("kept_clone"), "wall_s": round(float(wall), 1),
            **({"wall_s_partial": True} if partial else {})}


def _best_policy_keeper(run: _Run, model: MAPPO, state: TrainingState, save, policy_meta, resuming: bool):
    """``train.keep_best``: exports the policy of each new best validation point to ``best/``."""
    export_best = lambda row: export_policy(  # noqa: E731
        model.policy, run.best / POLICY_FILE,
        policy_meta() | {"selected": "best validation point", "validation": jsonable(row)})
    keeper = BestPolicyKeeper(state, save, export_best)
    if resuming:
        keeper.reconcile(_exported_env_steps(run.best), _curve_row(run.curve, state.best_env_steps))
    return keeper


def _export(run: _Run, model: MAPPO, state: TrainingState, exp: Experiment, policy_meta, kept_best: bool) -> None:
    """``final/`` (full SB3 state + the deployable policy), best/'s provenance, run.json's summary."""
    run.final.mkdir(exist_ok=True)
    shutil.copy2(run.model, run.final / "model.zip")
    shutil.copy2(run.vecnorm, run.final / "vecnormalize.pkl")
    export_policy(model.policy, run.final / POLICY_FILE, policy_meta())
    if kept_best and (run.best / "policy.json").is_file():  # the run it was selected from
        best_meta = json.loads((run.best / "policy.json").read_text())
        write_json(run.best / "policy.json", best_meta | {"selected_from_env_steps": state.env_steps})
    finish_run(run, env_steps=state.env_steps, agent_steps=state.env_steps * exp.env.num_robots, wall_s=state.wall_s)


def _exported_env_steps(best_dir: Path) -> int | None:
    """The env steps of the policy in ``best/`` (None when there is none)."""
    try:
        return int(json.loads((best_dir / "policy.json").read_text())["env_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _curve_row(path: Path, env_steps: int | None) -> dict | None:
    """The curve row written at ``env_steps`` (None when there is none)."""
    if env_steps is None or not path.exists():
        return None
    with path.open() as fh:
        rows = [r for r in csv.DictReader(fh) if int(float(r["env_steps"])) == env_steps]
    return rows[-1] if rows else None


def curve_has(path: Path, env_steps: int) -> bool:
    if not path.exists():
        return False
    lines = path.read_text().strip().splitlines()
    return len(lines) > 1 and int(float(lines[-1].split(",")[0])) == env_steps


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt
