"""MAPPO on masp's 4-shuttle fleet with TorchRL, as a third-party client would write it.

The env is masp's named N = 4 fleet task, ``fleet_n4`` (a 10x10 grid, Poisson demand, stop actions with
action masks, the team's service reward), created with ``masp.envs.shuttle_v0.parallel_env(task="fleet_n4")``
and wrapped in TorchRL's ``PettingZooWrapper(return_state=True, use_mask=True)``. The four shuttles form
one group, ``"shuttle"``: a shared actor (``MultiAgentMLP``, one set of weights applied per agent) samples
from a ``MaskedCategorical`` over the env's action mask, and a centralized critic reads the global state
(``env.state()``) and gives one value per agent. A ``Collector`` (TorchRL 0.15's name for the
single-process ``SyncDataCollector``) gathers batches, ``GAE`` computes advantages and ``ClipPPOLoss``
trains both nets for a few epochs per batch.

Each iteration prints the mean return of the episodes finished in its batch; at the end the greedy policy
(the argmax of the masked logits) drives the raw PettingZoo env on a few seeded episodes, beside uniformly
random valid actions, scored with masp's own metrics (``infos[agent]["episode"]["metrics"]``). W and IV
are means over the passengers served: read them beside "served" (a few thousand frames is a smoke run,
and its greedy policy often holds and serves few; the trainers in masp.algos are the real baselines).

Run (needs ``pip install torchrl==0.15.0`` beside masp, gymnasium 1.x and PettingZoo 1.28):

    python examples/torchrl_mappo.py --frames 4000 --seed 0
"""

import argparse
import time

import numpy as np
import torch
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
parser.add_argument("--frames", type=int, default=4000, help="total env steps to train on (default 4000)")
parser.add_argument("--frames-per-batch", type=int, default=1000, help="env steps per PPO iteration (default 1000)")
parser.add_argument("--epochs", type=int, default=4, help="PPO epochs per batch (default 4)")
parser.add_argument("--eval-episodes", type=int, default=5, help="seeded greedy episodes at the end (default 5)")
parser.add_argument("--seed", type=int, default=0, help="seed of torch, the collector and the eval (default 0)")
args = parser.parse_args()
torch.manual_seed(args.seed)
torch.set_num_threads(1)

# --- the env: masp's N = 4 fleet, wrapped for TorchRL -------------------------------------------------
TASK = "fleet_n4"
env = PettingZooWrapper(
    shuttle_v0.parallel_env(task=TASK),
    return_state=True,  # adds the root "state" key: the critic's input
    use_mask=True,  # ("shuttle", "mask"): which agents are alive
    categorical_actions=True,  # integer actions; ("shuttle", "action_mask") from the observation dict
    seed=args.seed,
)
GROUP = "shuttle"  # PettingZooWrapper groups shuttle_0 ... shuttle_3 by their name's prefix
n_agents = len(env.group_map[GROUP])
env = TransformedEnv(env, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))
check_env_specs(env)
OBS = (GROUP, "observation", "observation")  # the wrapper keeps the rest of the obs dict under "observation"
obs_dim = env.observation_spec[OBS].shape[-1]
state_dim = env.observation_spec["state"].shape[-1]
n_actions = env.full_action_spec[GROUP, "action"].space.n
print(f"{n_agents} shuttles, observation {obs_dim}, state {state_dim}, {n_actions} actions")

# --- the shared actor: one MLP applied per agent, masked categorical actions --------------------------
actor_net = MultiAgentMLP(
    n_agent_inputs=obs_dim,
    n_agent_outputs=n_actions,
    n_agents=n_agents,
    centralized=False,  # each shuttle sees its own observation
    share_params=True,  # ... through the same weights
    depth=2,
    num_cells=64,
    activation_class=nn.Tanh,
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


# --- the centralized critic: the global state in, one value per agent out ------------------------------
class StateCritic(nn.Module):
    def __init__(self):
        super().__init__()
        self.mlp = MLP(in_features=state_dim, out_features=n_agents, depth=2, num_cells=128, activation_class=nn.Tanh)

    def forward(self, state):
        return self.mlp(state).unsqueeze(-1)  # (..., n_agents, 1), the shape of ("shuttle", "reward")


critic = TensorDictModule(StateCritic(), in_keys=["state"], out_keys=[(GROUP, "state_value")])

# --- collector, PPO loss, GAE ------------------------------------------------------------------------
collector = Collector(
    env,
    actor,
    frames_per_batch=args.frames_per_batch,
    total_frames=args.frames,
    device="cpu",
    auto_register_policy_transforms=False,
)
buffer = ReplayBuffer(
    storage=LazyTensorStorage(args.frames_per_batch), sampler=SamplerWithoutReplacement(), batch_size=250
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
loss_module.set_keys(  # after the estimator: set_keys passes the keys on to it
    reward=(GROUP, "reward"),
    action=(GROUP, "action"),
    sample_log_prob=(GROUP, "action_log_prob"),
    value=(GROUP, "state_value"),
    done=(GROUP, "done"),
    terminated=(GROUP, "terminated"),
)
optimizer = torch.optim.Adam(loss_module.parameters(), lr=3e-4)

# --- training --------------------------------------------------------------------------------------
start = time.time()
for iteration, batch in enumerate(collector):
    with torch.no_grad():
        loss_module.value_estimator(batch, params=loss_module.critic_network_params, target_params=None)
    buffer.extend(batch.reshape(-1))
    for _ in range(args.epochs):
        for _ in range(args.frames_per_batch // buffer.batch_size):
            losses = loss_module(buffer.sample())
            loss = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(loss_module.parameters(), 1.0)
            optimizer.step()
    collector.update_policy_weights_()
    done = batch["next", GROUP, "done"].any(-2).squeeze(-1)  # the steps that ended an episode
    returns = batch["next", GROUP, "episode_reward"][done].mean(-2)  # per episode, averaged over agents
    mean_return = (
        f"{returns.mean().item():8.2f} over {len(returns)} episodes" if len(returns) else "     (no episode ended)"
    )
    print(
        f"iteration {iteration}: frames {(iteration + 1) * args.frames_per_batch:6d}, mean episode reward {mean_return}"
    )
collector.shutdown()
print(f"trained on {args.frames} frames in {time.time() - start:.1f} s")


# --- evaluation on the raw PettingZoo env, with masp's own metrics ----------------------------------
def run_episode(seed, greedy):
    raw = shuttle_v0.parallel_env(task=TASK)
    observations, infos = raw.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while raw.agents:
        obs = torch.as_tensor(np.stack([observations[a]["observation"] for a in raw.agents]))
        mask = torch.as_tensor(np.stack([observations[a]["action_mask"] for a in raw.agents])).bool()
        if greedy:
            with torch.no_grad():
                choice = actor_net(obs).masked_fill(~mask, float("-inf")).argmax(-1).tolist()
        else:
            choice = [rng.choice(np.flatnonzero(m)) for m in mask.numpy()]
        observations, _, _, _, infos = raw.step(dict(zip(raw.agents, choice)))
    return next(info["episode"]["metrics"] for info in infos.values() if "episode" in info)


print(f"\nmasp metrics over {args.eval_episodes} seeded episodes (means over served passengers, then episodes)")
print(f"{'policy':>14} {'served':>12} {'wait W':>8} {'in-veh IV':>10} {'W+IV':>8}")
for name, greedy in (("MAPPO greedy", True), ("random valid", False)):
    runs = [run_episode(1000 + i, greedy) for i in range(args.eval_episodes)]
    served = f"{sum(m['served'] for m in runs)}/{sum(m['requests'] for m in runs)}"
    wait, ride, service = (np.nanmean([m[k] for m in runs]) for k in ("mean_wait", "mean_in_vehicle", "mean_service"))
    print(f"{name:>14} {served:>12} {wait:8.2f} {ride:10.2f} {service:8.2f}")
