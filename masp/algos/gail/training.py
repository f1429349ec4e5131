"""Training a GAIL -> PPO run: the expert data, the stage loop (a cloning, GAIL or PPO stage each, with its
checkpoint and record), the final save, and the trained policy's evaluation beside the expert's.

Outputs of ``train(config, run_dir)``: ``config.yaml``; ``demonstrations.npz/.json``;
``stage_{k}_{algo}.zip`` (+ ``stage_{k}_{algo}_discriminator.pt`` once a GAIL stage ran);
``progress.json``; ``curves.csv`` and ``curves.png``; ``tensorboard/stage_{k}_{algo}/``;
``ppo_final.zip``; ``eval.json``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from imitation.algorithms.adversarial.gail import GAIL
from imitation.data.types import TrajectoryWithRew
from imitation.rewards.reward_nets import BasicRewardNet
from imitation.util import logger as imitation_logger
from stable_baselines3 import PPO
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.vec_env import VecEnv
from tqdm.auto import tqdm

from masp.algos.cloning.recording import make_expert
from masp.algos.gail import demonstrations as demos
from masp.algos.gail.config import TrainConfig, config_dump, stage_name
from masp.algos.gail.model import (
    action_probabilities,
    apply_stage,
    build_discriminator,
    build_model,
    effective_hyperparameters,
    probe_observations,
)
from masp.algos.gail.resume import load_resume, previous_curves
from masp.algos.gail.stages import CURVE_FIELDS, CURVE_PANELS, StageMonitor, behaviour_clone, dagger
from masp.algos.gail.wrappers import make_venv
from masp.algos.sb3.policy import LearnedPolicy
from masp.core import strict_json
from masp.core.outputs import atomic_write, write_curves


def expert_demonstrations(config: TrainConfig, run_dir: Path) -> list[TrajectoryWithRew]:
    """Load ``run_dir``'s copy, else the configured file or a fresh recording (saved into ``run_dir``)."""
    local = run_dir / "demonstrations.npz"
    if local.exists():
        return demos.load_demonstrations(local, config.env)[0]
    if config.demonstrations is not None:
        trajs, metadata = demos.load_demonstrations(config.demonstrations, config.env)
    else:
        expert = config.expert
        trajs = demos.record_expert(config.env, expert.policy, expert.n_episodes, expert.seed, expert.noise)
        metadata = {"env": config.env, "expert": expert.policy, "seed": expert.seed, "noise": expert.noise}
    demos.save_demonstrations(local, trajs, metadata)
    return trajs


def pad_to_horizon(
    trajs: Sequence[TrajectoryWithRew], horizon: int, n_actions: int, rng: np.random.Generator
) -> list[TrajectoryWithRew]:
    """Expert trajectories as the fixed-horizon env would show them: cut at ``horizon`` steps, or
    continued in the absorbing state (last observation, random action, reward 0) up to it."""
    out = []
    for t in trajs:
        steps = min(len(t.acts), horizon)
        pad = horizon - steps
        obs = np.concatenate([t.obs[: steps + 1], np.repeat(t.obs[steps : steps + 1], pad, axis=0)])
        acts = np.concatenate([t.acts[:steps], rng.integers(n_actions, size=pad)])
        rews = np.concatenate([t.rews[:steps], np.zeros(pad, np.float32)])
        infos = None if t.infos is None else np.array(list(t.infos[:steps]) + [{}] * pad, dtype=object)
        out.append(TrajectoryWithRew(obs=obs, acts=acts, infos=infos, terminal=True, rews=rews))
    return out


def _write_json(path: Path, data: Any) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(strict_json.dumps(data, indent=2)))


def _training_data(
    config: TrainConfig, run_dir: Path, dagger_data: list[TrajectoryWithRew] | None, n_actions: int
) -> tuple[list[TrajectoryWithRew], list[TrajectoryWithRew]]:
    """(the demonstrations BC and DAgger stages fit, those GAIL's discriminator sees: padded to the
    horizon with ``gail.fixed_horizon``)."""
    expert = expert_demonstrations(config, run_dir) if dagger_data is None else dagger_data
    if not config.gail.fixed_horizon:
        return expert, expert
    return expert, pad_to_horizon(expert, config.horizon(), n_actions, np.random.default_rng(config.seed))


@dataclass
class _Run:
    """What the stages of one run share and change."""

    config: TrainConfig
    run_dir: Path
    model: PPO
    probe: np.ndarray  # fixed observations whose action probabilities progress.json records
    start: int = 0  # the first stage to run
    completed: list[dict] = field(default_factory=list)  # progress.json's stage records
    curves: list[dict] = field(default_factory=list)  # curves.csv's rows
    clock: list[float] = field(default_factory=lambda: [0.0])  # seconds inside the envs
    reward_net: BasicRewardNet | None = None
    disc_state: dict | None = None  # the discriminator and its optimiser after the last GAIL stage
    expert: list[TrajectoryWithRew] | None = None  # what bc and dagger stages fit (grown by DAgger)
    gail_expert: list[TrajectoryWithRew] | None = None  # what GAIL's discriminator sees


def train(
    config: TrainConfig | str | Path, run_dir: str | Path, resume_from: str | Path | None = None, progress: bool = True
) -> Path:
    """Run the stages of ``config`` in order; returns the path of ``run_dir/ppo_final.zip``.

    ``resume_from``: a ``stage_{k}_{algo}.zip`` of an earlier run of the same config (possibly in
    ``run_dir`` itself); training continues with stage k + 1 from its weights and discriminator.
    """
    if not isinstance(config, TrainConfig):
        config = TrainConfig.from_yaml(config)
    run_dir = Path(run_dir)
    if resume_from is None and (run_dir / "progress.json").exists():
        raise ValueError(
            f"{run_dir} already holds a run (progress.json); resume it with resume_from="
            f"{run_dir}/stage_{{k}}_{{algo}}.zip or choose another run_dir"
        )
    th.set_num_threads(config.torch_threads)
    run = _start_run(config, run_dir, None if resume_from is None else Path(resume_from))
    _add_discriminator(run)
    if any(s.algo in ("bc", "dagger", "gail") for s in config.stages):
        run.expert, run.gail_expert = _training_data(config, run_dir, run.expert, int(run.model.action_space.n))
    for index in range(run.start, len(config.stages)):
        stage_run = _cloning_stage if config.stages[index].algo in ("bc", "dagger") else _learning_stage
        run.completed.append(stage_run(run, index, progress))
        # After every stage, so that a resume from its checkpoint finds the curves up to it.
        write_curves(run.curves, run_dir / "curves", "timesteps", CURVE_PANELS, CURVE_FIELDS, phase="algo")
        _write_json(run_dir / "progress.json", {"config": config_dump(config), "stages": run.completed})
    final = atomic_write(run_dir / "ppo_final.zip", run.model.save)
    if config.eval.n_episodes:
        _write_json(run_dir / "eval.json", evaluate(config, final))
    return final


def _start_run(config: TrainConfig, run_dir: Path, resume_from: Path | None) -> _Run:
    """A fresh run, or one resumed from ``resume_from`` (read and checked in full before anything in
    ``run_dir`` is written); writes ``config.yaml``."""
    probe = probe_observations(config)
    clock = [0.0]
    if resume_from is not None:
        start, completed, model, disc_state, dagger_data = load_resume(resume_from, config, clock)
        run = _Run(
            config,
            run_dir,
            model,
            probe,
            start,
            completed,
            clock=clock,
            disc_state=disc_state,
            expert=dagger_data,
            curves=previous_curves(resume_from.parent / "curves.csv", start - 1),
        )
    else:
        (run_dir / "curves.csv").unlink(missing_ok=True)
        run = _Run(config, run_dir, build_model(config, make_venv(config, clock, for_gail=False)), probe, clock=clock)
    run_dir.mkdir(parents=True, exist_ok=True)
    dump = yaml.safe_dump(config_dump(config), sort_keys=False)
    atomic_write(run_dir / "config.yaml", lambda tmp: tmp.write_text(dump))
    return run


def _add_discriminator(run: _Run) -> None:
    """The run's discriminator, if a stage is GAIL's: the same initial one whatever ran before (resume),
    then the checkpoint's weights."""
    if not any(s.algo == "gail" for s in run.config.stages):
        return
    with th.random.fork_rng():
        th.manual_seed(run.config.seed)
        run.reward_net = build_discriminator(run.config, run.model.observation_space, run.model.action_space)
    if run.disc_state is not None:
        run.reward_net.load_state_dict(run.disc_state["reward_net"])


def _learning_stage(run: _Run, index: int, progress: bool) -> dict:
    """Run gail or ppo stage ``index`` and save its checkpoint (and discriminator); returns its record."""
    config, model, stage = run.config, run.model, run.config.stages[index]
    name = stage_name(index, stage)
    per_round = stage.n_steps * config.n_envs
    rounds = math.ceil(stage.timesteps / per_round)
    apply_stage(model, stage)
    # Fresh env copies for every stage: the faithful env keeps state across resets (its stale
    # guidance), so reusing them would make a stage depend on how the previous one ended.
    venv = make_venv(config, run.clock, for_gail=stage.algo == "gail")
    bar = _progress_bar(progress, name, rounds * per_round)
    monitor = StageMonitor(index, stage.algo, run.curves, run.probe, on_rollout=bar.update)
    tb_dir = run.run_dir / "tensorboard" / name
    env_before, wall_before, steps_before = run.clock[0], time.perf_counter(), model.num_timesteps
    if stage.algo == "gail":
        _gail_stage(run, index, venv, monitor, tb_dir, rounds * per_round)
    else:
        model.set_env(venv)
        model.set_random_seed(config.seed + 1000 * index)
        model.set_logger(sb3_logger.configure(str(tb_dir), ["tensorboard", "csv"]))
        model.learn(rounds * per_round, callback=monitor, reset_num_timesteps=False)
    bar.close()
    venv.close()
    checkpoint = atomic_write(run.run_dir / f"{name}.zip", model.save)
    record = {
        "index": index,
        "algo": stage.algo,
        "checkpoint": checkpoint.name,
        "timesteps": model.num_timesteps - steps_before,
        "total_timesteps": model.num_timesteps,
        "rollouts": monitor.rollouts,
        "steps_per_rollout": sorted(set(monitor.rollout_steps)),
        "wall_s": time.perf_counter() - wall_before,
        "env_s": run.clock[0] - env_before,
        "requested": stage.as_dict(),
        "effective": effective_hyperparameters(model),
        "probe_before_first_update": monitor.probe_before_first_update.tolist(),
        "probe_end": action_probabilities(model, run.probe).tolist(),
    }
    if run.disc_state is not None:
        atomic_write(run.run_dir / f"{name}_discriminator.pt", lambda tmp: th.save(run.disc_state, tmp))
        record["discriminator"] = f"{name}_discriminator.pt"
    return record


def _gail_stage(run: _Run, index: int, venv: VecEnv, monitor: StageMonitor, tb_dir: Path, timesteps: int) -> None:
    config = run.config
    trainer = GAIL(
        demonstrations=run.gail_expert,
        demo_batch_size=config.gail.demo_batch_size,
        venv=venv,
        gen_algo=run.model,
        reward_net=run.reward_net,
        n_disc_updates_per_round=config.gail.n_disc_updates_per_round,
        disc_opt_kwargs={"lr": config.gail.disc_learning_rate},
        allow_variable_horizon=not config.gail.fixed_horizon,
        log_dir=tb_dir,
        custom_logger=imitation_logger.configure(tb_dir, ["tensorboard", "csv"]),
    )
    if run.disc_state is not None:
        # imitation builds a fresh Adam per trainer; carry its moments over from the last GAIL stage.
        trainer._disc_opt.load_state_dict(run.disc_state["optimizer"])
    trainer.gen_callback = CallbackList([trainer.gen_callback, monitor])
    run.model.set_random_seed(config.seed + 1000 * index)  # after GAIL set the env, so it seeds that one
    trainer.train(timesteps)
    run.disc_state = {"reward_net": run.reward_net.state_dict(), "optimizer": trainer._disc_opt.state_dict()}


def _cloning_stage(run: _Run, index: int, progress: bool) -> dict:
    """Run bc or dagger stage ``index`` (DAgger grows ``run.expert``) and save its checkpoint; returns
    the stage's record."""
    config, model, stage = run.config, run.model, run.config.stages[index]
    name = stage_name(index, stage)
    wall_before = time.perf_counter()
    apply_stage(model, stage)
    if stage.algo == "bc":
        fit = behaviour_clone(model, run.expert, stage, config.seed + 1000 * index)
    else:
        run.expert, fit = dagger(model, run.expert, stage, config, index, progress)
        demos.save_demonstrations(
            run.run_dir / f"{name}_demonstrations.npz",
            run.expert,
            {"env": config.env, "expert": config.expert.policy, "dagger_stage": index},
        )
    checkpoint = atomic_write(run.run_dir / f"{name}.zip", model.save)
    return {
        "index": index,
        "algo": stage.algo,
        "checkpoint": checkpoint.name,
        **fit,
        "wall_s": time.perf_counter() - wall_before,
        "requested": stage.as_dict(),
        "probe_end": action_probabilities(model, run.probe).tolist(),
    }


def _progress_bar(enabled: bool, name: str, total: int):
    """A bar counting the stage's env steps (a no-op when disabled). In GAIL stages imitation 1.0.1
    also draws its own bar of rounds, which it offers no switch for."""
    return tqdm(total=total, desc=name, unit="step", disable=not enabled)


def evaluate(config: TrainConfig, model_path: str | Path) -> dict:
    """The trained policy, and the expert planner if there is one, on the same seeded episodes."""
    ev = config.eval
    policy = LearnedPolicy.load(model_path, deterministic=ev.deterministic)
    result = {
        "seed": ev.seed,
        "n_episodes": ev.n_episodes,
        "policy": demos.summarize(demos.rollout_policy(config.env, policy, ev.n_episodes, ev.seed)),
    }
    if config.expert is not None:
        expert = make_expert(config.expert.policy)
        result["expert"] = {
            "name": config.expert.policy,
            **demos.summarize(demos.rollout_policy(config.env, expert, ev.n_episodes, ev.seed)),
        }
    return result
