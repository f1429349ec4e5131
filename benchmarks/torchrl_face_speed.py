"""Env frames (one copy's step: N vehicle actions) per CPU-second that a TorchRL ``Collector`` gathers from masp's
fleet: through ``PettingZooWrapper`` on ``parallel_env`` (``examples/torchrl_mappo.py --face pettingzoo``), and
through the batched core's TorchRL face ``shuttle_v0.torchrl_env(num_envs=B)`` (its default ``--face batched``),
beside the TorchRL face stepped by hand without a policy, and the numpy face ``vector_env`` stepped bare at the
same B (the core's own cost, ``state()`` included).

The collector's policy is the one of the examples (a shared ``MultiAgentMLP`` actor sampling a
``MaskedCategorical`` over the action mask, untrained), so the figures hold the policy's forward pass and
TorchRL's bookkeeping as a training run does; the bare numpy face draws random allowed actions. Each round
times every face once, alternately (the machine's speed drifts), and the best round of each is printed.

    python benchmarks/torchrl_face_speed.py [--task fleet_n4] [--batches 16,256] [--frames 4000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import PettingZooWrapper
from torchrl.modules import MaskedCategorical, MultiAgentMLP, ProbabilisticActor

from masp.envs import shuttle_v0


def masked_actor(env, group: str, observation) -> ProbabilisticActor:
    """The examples' shared actor over ``env``'s ``group``, reading ``observation``."""
    spec = env.full_action_spec[group, "action"]
    net = MultiAgentMLP(
        n_agent_inputs=env.observation_spec[observation].shape[-1],
        n_agent_outputs=spec.space.n,
        n_agents=env.full_observation_spec[group].shape[-1],
        centralized=False,
        share_params=True,
        depth=2,
        num_cells=64,
        activation_class=nn.Tanh,
    )
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=[observation], out_keys=[(group, "logits")]),
        spec=spec,
        in_keys={"logits": (group, "logits"), "mask": (group, "action_mask")},
        out_keys=[(group, "action")],
        distribution_class=MaskedCategorical,
    )


def collected_per_second(env, actor, frames: int, frames_per_batch: int) -> float:
    """Frames per CPU-second a ``Collector`` gathers from ``env`` under ``actor`` (its setup untimed)."""
    total_frames = -(-frames // frames_per_batch) * frames_per_batch  # whole batches
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        device="cpu",
        auto_register_policy_transforms=False,
    )
    batches = iter(collector)
    start, total = time.process_time(), 0
    for batch in batches:
        total += batch.numel()
    spent = time.process_time() - start
    collector.shutdown()
    return total / spent


def pettingzoo_wrapper(task: str, frames: int) -> float:
    env = PettingZooWrapper(
        shuttle_v0.parallel_env(task=task), return_state=True, use_mask=True, categorical_actions=True, seed=0
    )
    actor = masked_actor(env, "shuttle", ("shuttle", "observation", "observation"))  # the wrapper's nesting
    return collected_per_second(env, actor, frames, 500)


def torchrl_face(task: str, copies: int, frames: int) -> float:
    env = shuttle_v0.torchrl_env(task=task, num_envs=copies)
    env.set_seed(0)
    per_batch = copies * max(1, 500 // copies)
    return collected_per_second(env, masked_actor(env, "agents", ("agents", "observation")), frames, per_batch)


def torchrl_face_bare(task: str, copies: int, frames: int) -> float:
    """The TorchRL face stepped by hand (``step_and_maybe_reset``, as the collector steps it) under random
    allowed actions drawn outside the timed calls: the face without the policy and the collector."""
    env = shuttle_v0.torchrl_env(task=task, num_envs=copies)
    env.set_seed(0)
    td = env.reset()
    steps, spent = max(1, frames // copies), 0.0
    for _ in range(steps):
        masks = td["agents", "action_mask"]
        td["agents", "action"] = (torch.rand(masks.shape) * masks).argmax(-1)
        start = time.process_time()
        _, td = env.step_and_maybe_reset(td)
        spent += time.process_time() - start
    return steps * copies / spent


def numpy_face(task: str, copies: int, frames: int) -> float:
    env = shuttle_v0.vector_env(task=task, num_envs=copies)
    observations, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps, spent = max(1, frames // copies), 0.0
    for _ in range(steps):
        actions = (rng.random(observations["action_mask"].shape) * observations["action_mask"]).argmax(-1)
        start = time.process_time()
        observations, *_ = env.step(actions)
        env.state()  # the critic's input, which the TorchRL face returns every step
        spent += time.process_time() - start
    return steps * copies / spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="fleet_n4", help="the fleet task (default fleet_n4)")
    parser.add_argument("--batches", default="16,256", help="copies B of the batched faces, comma-separated")
    parser.add_argument("--frames", type=int, default=4000, help="frames per face and round (default 4000)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds; the best of each face is printed")
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    if args.frames < 1 or args.rounds < 1 or min(batches) < 1:
        parser.error("--frames, --rounds and every --batches entry must be at least 1")
    torch.manual_seed(0)
    torch.set_num_threads(1)
    faces = {"PettingZooWrapper(parallel_env)": lambda: pettingzoo_wrapper(args.task, args.frames)}
    for b in batches:
        faces[f"torchrl_env B={b}"] = lambda b=b: torchrl_face(args.task, b, max(args.frames, 4 * b))
        faces[f"torchrl_env B={b} (no policy)"] = lambda b=b: torchrl_face_bare(args.task, b, max(args.frames, 4 * b))
        faces[f"vector_env B={b} (bare)"] = lambda b=b: numpy_face(args.task, b, max(args.frames, 4 * b))
    best = dict.fromkeys(faces, 0.0)
    for _ in range(args.rounds):
        for name, measure in faces.items():
            best[name] = max(best[name], measure())
    base = best["PettingZooWrapper(parallel_env)"]
    print(f"{args.task}: frames per CPU-second, best of {args.rounds} rounds of {args.frames} frames")
    for name, rate in best.items():
        print(f"{name:>34} {rate:10.0f}  {rate / base:6.1f}x the wrapper")


if __name__ == "__main__":
    main()
