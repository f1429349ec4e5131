"""Vehicle-steps per wall-second of the fleet core on torch tensors (``masp.envs.fleet.torch_core``) beside the
numpy core, over B, with observations, action masks and auto-resets: on the CPU, and on every CUDA device torch
sees (the GPU curve; none is needed).

Both play uniform random allowed actions, drawn with the face's own library outside the timed calls (on the
device for the torch core, so nothing crosses to the CPU but what the step itself syncs: the count of ended
copies, the widths of the waiting lists). Wall time, with the device synchronized before the clock is read.
Each round times every (core, device) once at each B, alternately (the machine's speed drifts), and the best
round of each is printed. ``--threads`` sets torch's CPU threads (1 by default: the numpy core runs on one).

    python benchmarks/fleet_torch_core.py [--task fleet_n4] [--copies 64,256,1024,4096] [--steps 50]
        [--rounds 3] [--threads 1] [--devices cpu,cuda]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from masp.envs import shuttle_v0
from masp.envs.fleet.torch_core import TorchFleetVectorEnv

WARM_UP = 10  # untimed steps first: the tables, the first request columns, the device's kernels


def _numpy_actions(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return (rng.random(masks.shape) * masks).argmax(-1)


def _torch_actions(masks: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    noise = torch.rand(masks.shape, generator=generator, device=masks.device)
    return (noise * masks).argmax(-1)


def _synchronized(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize(device)


def steps_per_second(task: str, copies: int, steps: int, device: str | None) -> float:
    """Vehicle-steps per wall-second of ``steps`` steps of ``copies`` copies: the numpy core when ``device`` is
    None, else the torch core on ``device``."""
    if device is None:
        envs = shuttle_v0.vector_env(task=task, num_envs=copies)
        rng = np.random.default_rng(0)
        choose = lambda masks: _numpy_actions(masks, rng)  # noqa: E731
    else:
        envs = TorchFleetVectorEnv(task=task, num_envs=copies, device=device)
        generator = torch.Generator(device=device).manual_seed(0)
        choose = lambda masks: _torch_actions(masks, generator)  # noqa: E731
    observations, _ = envs.reset(seed=0)
    for _ in range(WARM_UP):
        observations, *_ = envs.step(choose(observations["action_mask"]))
    spent = 0.0
    for _ in range(steps):
        actions = choose(observations["action_mask"])
        _synchronized(device or "cpu")
        start = time.perf_counter()
        observations, *_ = envs.step(actions)
        _synchronized(device or "cpu")
        spent += time.perf_counter() - start
    return copies * envs.config.n_shuttles * steps / spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="fleet_n4")
    parser.add_argument("--copies", default="64,256,1024,4096", help="comma-separated B values")
    parser.add_argument("--steps", type=int, default=50, help="timed steps at each B")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch's CPU threads")
    parser.add_argument("--devices", default="", help="torch devices (default: cpu and every CUDA device)")
    args = parser.parse_args()
    copies = [int(b) for b in args.copies.split(",")]
    if min(copies) < 1 or args.steps < 1 or args.rounds < 1 or args.threads < 1:
        parser.error("--copies, --steps, --rounds and --threads take integers >= 1")
    torch.set_num_threads(args.threads)
    devices = args.devices.split(",") if args.devices else ["cpu"]
    if not args.devices:
        devices += [f"cuda:{i}" for i in range(torch.cuda.device_count())]
    cores = [("numpy", None)] + [(f"torch {d}", d) for d in devices]
    best = {(name, b): 0.0 for name, _ in cores for b in copies}
    for _ in range(args.rounds):
        for b in copies:
            for name, device in cores:
                best[name, b] = max(best[name, b], steps_per_second(args.task, b, args.steps, device))
    names = [name for name, _ in cores]
    print(f"{args.task}: vehicle-steps per wall-second, best of {args.rounds} rounds, torch threads {args.threads}")
    ratios = " ".join(f"{'/ numpy':>9}" for _ in names[1:])
    print(f"{'B':>6} " + " ".join(f"{name:>14}" for name in names) + " " + ratios)
    for b in copies:
        rates = [best[name, b] for name in names]
        ratios = " ".join(f"{rate / rates[0]:>8.2f}x" for rate in rates[1:])
        print(f"{b:>6} " + " ".join(f"{rate:>14,.0f}" for rate in rates) + " " + ratios)


if __name__ == "__main__":
    main()
