"""MAPPO (or IPPO) on masp's 4-shuttle fleet with TorchRL, as a third-party client would write it, on either of
two faces.

The env is masp's named N = 4 fleet task, ``fleet_n4`` (a 10x10 grid, Poisson demand, stop actions with action
masks, the team's service reward), reached one of two ways (``--face``):

* ``batched`` (the default): ``shuttle_v0.torchrl_env(task="fleet_n4", num_envs=B)``, B copies of the fleet stepped as
  arrays in one TorchRL env of batch size [B], the vehicles in the group ``"agents"``; a copy whose episode ends is
  restarted by the collector's partial reset while the others play on; with ``--backend torch`` the fleet's core
  itself runs as torch tensors on ``--device`` (on a GPU, the env, the nets and the collector all stay there);
* ``pettingzoo``: ``shuttle_v0.parallel_env(task="fleet_n4")`` wrapped in TorchRL's generic
  ``PettingZooWrapper(return_state=True, use_mask=True)``, one copy, the vehicles in the group ``"shuttle"``.

A shared actor (``MultiAgentMLP``, one set of weights applied per agent) samples from a ``MaskedCategorical`` over
the env's action mask, and a centralized critic reads the global state and gives one value per agent (MAPPO; with
``--critic local`` each agent's value is read from its own observation instead: IPPO, the two PPO algorithms
BenchMARL names, made of the same TorchRL pieces). A
``Collector`` gathers batches, ``GAE`` computes advantages and ``ClipPPOLoss`` trains both nets for a few epochs per
batch. Each iteration prints the mean return of the episodes finished in its batch and the collector's frames per
second; at the end the greedy policy (the argmax of the masked logits) and uniformly random valid actions play
seeded episodes on the numpy face (``shuttle_v0.vector_env``, one copy per episode), scored with masp's metrics:
W, IV and W + IV are means over the passengers served, so read them beside "served" (a few thousand frames is a
smoke run; masp.algos holds the real baselines).

Run (needs the torchrl extra: ``pip install torchrl==0.15.0`` beside masp, gymnasium 1.x and PettingZoo 1.28):

    python examples/torchrl_mappo.py --frames 8000 --num-envs 16 --seed 0
    python examples/torchrl_mappo.py --face pettingzoo --frames 8000
    python examples/torchrl_mappo.py --critic local --frames 8000
    python examples/torchrl_mappo.py --backend torch --device cuda --num-envs 1024 --frames-per-batch 102400
"""

import argparse
import time

import torch
from fleet_scores import greedy, mean_episode_reward, print_scores  # examples/fleet_scores.py
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector  # TorchRL 0.15: what SyncDataCollector was before
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import PettingZooWrapper, RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MLP, MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from masp.envs import shuttle_v0

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--face", choices=("batched", "pettingzoo"), default="batched", help="the env's face (see above)")
parser.add_argument("--frames", type=int, default=8000, help="total env steps over all copies (default 8000)")
parser.add_argument("--num-envs", type=int, default=16, help="batched: copies stepped together (default 16)")
parser.add_argument("--frames-per-batch", type=int, default=1600, help="env steps per PPO iteration (default 1600)")
parser.add_argument("--epochs", type=int, default=4, help="PPO epochs per batch (default 4)")
parser.add_argument("--minibatch", type=int, default=400, help="env steps per PPO minibatch (default 400)")
parser.add_argument("--eval-episodes", type=int, default=5, help="seeded episodes per policy at the end (default 5)")
parser.add_argument("--seed", type=int, default=0, help="seed of torch, the env and the eval (default 0)")
parser.add_argument("--backend", choices=("numpy", "torch"), default="numpy", help="batched: the core's arrays")
parser.add_argument("--device", default="cpu", help="where the nets, the collector and a torch core run (default cpu)")
parser.add_argument("--critic", choices=("state", "local"), default="state", help="state: MAPPO (default); local: IPPO")
args = parser.parse_args()
for name in ("frames", "num_envs", "frames_per_batch", "epochs", "minibatch", "eval_episodes"):
    if getattr(args, name) < 1:
        parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
copies = args.num_envs if args.face == "batched" else 1
if args.face == "pettingzoo" and (args.backend, args.device) != ("numpy", "cpu"):
    parser.error("--backend and --device are the batched face's")
if args.frames_per_batch % copies:
    parser.error(f"--frames-per-batch ({args.frames_per_batch}) must be a multiple of --num-envs ({copies})")
torch.manual_seed(args.seed)
torch.set_num_threads(1)

# --- the env: masp's N = 4 fleet for TorchRL --------------------------------------------------------
TASK = "fleet_n4"
if args.face == "batched":
    GROUP = "agents"
    env = shuttle_v0.torchrl_env(task=TASK, num_envs=copies, device=args.device, backend=args.backend)
    env.set_seed(args.seed)  # copy b's demand from default_rng(seed + b), as vector_env(...).reset(seed=seed)
    OBS = (GROUP, "observation")
else:
    GROUP = "shuttle"  # PettingZooWrapper groups shuttle_0 ... shuttle_3 by their name's prefix
    env = PettingZooWrapper(
        shuttle_v0.parallel_env(task=TASK),
        return_state=True,  # adds the root "state" key: the critic's input
        use_mask=True,  # (GROUP, "mask"): which agents are alive
        categorical_actions=True,  # integer actions; (GROUP, "action_mask") from the observation dict
        seed=args.seed,
    )
    OBS = (GROUP, "observation", "observation")  # the wrapper keeps the rest of the obs dict under "observation"
env = TransformedEnv(env, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))
check_env_specs(env)
n_agents = env.full_action_spec[GROUP, "action"].shape[-1]
obs_dim = env.observation_spec[OBS].shape[-1]
state_dim = env.observation_spec["state"].shape[-1]
n_actions = env.full_action_spec[GROUP, "action"].space.n
print(
    f"{args.face}: {copies} copies x {n_agents} shuttles, observation {obs_dim}, state {state_dim}, {n_actions} actions"
)

# --- the shared actor (one MLP applied per agent, masked categorical actions) and the critic -----------
actor_net = MultiAgentMLP(
    n_agent_inputs=obs_dim,
    n_agent_outputs=n_actions,
    n_agents=n_agents,
    centralized=False,
    share_params=True,
    depth=2,
    num_cells=64,
    activation_class=nn.Tanh,
    device=args.device,
)
actor = ProbabilisticActor(
    TensorDictModule(actor_net, in_keys=[OBS], out_keys=[(GROUP, "logits")]),
    spec=env.full_action_spec[GROUP, "action"],
    in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")},
    out_keys=[(GROUP, "action")],
    distribution_class=MaskedCategorical,
    return_log_prob=True,
    log_prob_key=(GROUP, "action_log_prob"),
)


class StateCritic(nn.Module):
    def __init__(self):
        super().__init__()
        self.mlp = MLP(
            in_features=state_dim,
            out_features=n_agents,
            depth=2,
            num_cells=128,
            activation_class=nn.Tanh,
            device=args.device,
        )

    def forward(self, state):
        return self.mlp(state).unsqueeze(-1)  # (..., n_agents, 1), the shape of ("agents", "reward")


if args.critic == "state":  # MAPPO: one critic of the global state, a value per agent
    critic = TensorDictModule(StateCritic(), in_keys=["state"], out_keys=[(GROUP, "state_value")])
else:  # IPPO: each agent's value from its own observation (a shared MLP, as the actor)
    local = MultiAgentMLP(
        obs_dim, 1, n_agents, centralized=False, share_params=True, depth=2, num_cells=128, device=args.device
    )
    critic = TensorDictModule(local, in_keys=[OBS], out_keys=[(GROUP, "state_value")])

# --- collector, PPO loss, GAE ------------------------------------------------------------------------
collector = Collector(
    env,
    actor,
    frames_per_batch=args.frames_per_batch,  # [B, frames_per_batch / B] per batch
    total_frames=args.frames,
    device=args.device,
    auto_register_policy_transforms=False,
)
buffer = ReplayBuffer(
    storage=LazyTensorStorage(args.frames_per_batch, device=args.device),
    sampler=SamplerWithoutReplacement(),
    batch_size=args.minibatch,
)
loss_module = ClipPPOLoss(
    actor_network=actor,
    critic_network=critic,
    clip_epsilon=0.2,
    entropy_coeff=0.01,
    normalize_advantage=True,
    normalize_advantage_exclude_dims=(-2,),  # advantages are (batch, agent, 1): normalize each agent apart
)
loss_module.make_value_estimator(GAE, gamma=0.99, lmbda=0.95, value_network=critic)
loss_module.set_keys(
    reward=(GROUP, "reward"),
    action=(GROUP, "action"),
    sample_log_prob=(GROUP, "action_log_prob"),
    value=(GROUP, "state_value"),
    done=(GROUP, "done"),
    terminated=(GROUP, "terminated"),
)
optimizer = torch.optim.Adam(loss_module.parameters(), lr=3e-4)

# --- training --------------------------------------------------------------------------------------
start = collected_at = time.time()
collect_seconds, frames = 0.0, 0
for iteration, batch in enumerate(collector):  # batched: [B, T], time last
    collect_seconds += time.time() - collected_at
    frames += batch.numel()
    with torch.no_grad():
        loss_module.value_estimator(batch, params=loss_module.critic_network_params, target_params=None)
    buffer.extend(batch.reshape(-1))
    for _ in range(args.epochs):
        for _ in range(max(1, batch.numel() // args.minibatch)):
            losses = loss_module(buffer.sample())
            loss = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(loss_module.parameters(), 1.0)
            optimizer.step()
    collector.update_policy_weights_()
    mean_return = mean_episode_reward(batch, GROUP)
    print(
        f"iteration {iteration}: frames {frames:6d}, mean episode reward {mean_return}, "
        f"collector {frames / collect_seconds:7.0f} frames/s"
    )
    collected_at = time.time()
collector.shutdown()
print(f"trained on {frames} frames in {time.time() - start:.1f} s (collecting {collect_seconds:.1f} s)")


# --- evaluation on the numpy face, with masp's own metrics --------------------------------------------
method = "MAPPO" if args.critic == "state" else "IPPO"
print_scores(f"{method} greedy", greedy(actor_net.cpu()), TASK, args.eval_episodes, args.seed)
