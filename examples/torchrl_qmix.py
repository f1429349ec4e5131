"""QMIX (or VDN) on masp's 4-shuttle fleet with TorchRL's value-decomposition pieces, on the batched face.

BenchMARL names QMIX and VDN among its value-based multi-agent algorithms; its ``torchrl<0.12`` pin keeps it off the
stack masp's TorchRL face runs on (0.15), so this script builds the same method from TorchRL's own parts, as
``torchrl_mappo.py`` does for MAPPO and IPPO. The env is ``shuttle_v0.torchrl_env(task="fleet_n4", num_envs=B)``:
B copies of the fleet stepped as arrays, the vehicles in the group ``"agents"``, a copy whose episode ends
restarted alone. A shared Q-network (``MultiAgentMLP``, one set of weights applied per vehicle) gives each
vehicle's action values; ``QValueModule`` takes the best allowed action under the env's action mask and
``EGreedyModule`` explores among allowed actions only. ``QMixer`` mixes the chosen values into the team's value
from the global ``"state"`` (monotone in each vehicle's value; ``--mixer vdn``: their sum), and ``QMixerLoss``
fits it by one-step TD to the team's reward (the mean of the vehicles' rewards) against a soft-updated target
network, from a replay buffer of past transitions. At the end the greedy policy and random valid actions play
seeded episodes on the numpy face, scored with masp's metrics (a few thousand frames is a smoke run).

Run (needs the torchrl extra: ``pip install torchrl==0.15.0`` beside masp, gymnasium 1.x and PettingZoo 1.28):

    python examples/torchrl_qmix.py --frames 8000 --num-envs 16 --seed 0
    python examples/torchrl_qmix.py --mixer vdn --frames 8000
"""

import argparse
import time

import torch
from fleet_scores import greedy, mean_episode_reward, print_scores  # examples/fleet_scores.py
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector  # TorchRL 0.15: what SyncDataCollector was before
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import EGreedyModule, MultiAgentMLP, QMixer, QValueModule, SafeSequential, VDNMixer
from torchrl.objectives import SoftUpdate, ValueEstimators
from torchrl.objectives.multiagent import QMixerLoss

from masp.envs import shuttle_v0

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--mixer", choices=("qmix", "vdn"), default="qmix", help="how vehicle values mix (default qmix)")
parser.add_argument("--frames", type=int, default=8000, help="total env steps over all copies (default 8000)")
parser.add_argument("--num-envs", type=int, default=16, help="copies stepped together (default 16)")
parser.add_argument("--frames-per-batch", type=int, default=800, help="env steps collected per iteration (default 800)")
parser.add_argument("--buffer", type=int, default=50_000, help="transitions the replay buffer keeps (default 50,000)")
parser.add_argument("--updates", type=int, default=20, help="gradient steps per iteration (default 20)")
parser.add_argument("--minibatch", type=int, default=256, help="transitions per gradient step (default 256)")
parser.add_argument("--eval-episodes", type=int, default=5, help="seeded episodes per policy at the end (default 5)")
parser.add_argument("--seed", type=int, default=0, help="seed of torch, the env and the eval (default 0)")
args = parser.parse_args()
for name in ("frames", "num_envs", "frames_per_batch", "buffer", "updates", "minibatch", "eval_episodes"):
    if getattr(args, name) < 1:
        parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
if args.frames_per_batch % args.num_envs:
    parser.error(f"--frames-per-batch ({args.frames_per_batch}) must be a multiple of --num-envs ({args.num_envs})")
torch.manual_seed(args.seed)
torch.set_num_threads(1)

# --- the env: B copies of masp's N = 4 fleet as one TorchRL env -------------------------------------------
TASK, GROUP = "fleet_n4", "agents"
env = shuttle_v0.torchrl_env(task=TASK, num_envs=args.num_envs)
env.set_seed(args.seed)
env = TransformedEnv(env, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))
check_env_specs(env)
action_spec = env.full_action_spec_unbatched
n_agents = env.full_action_spec[GROUP, "action"].shape[-1]
obs_dim = env.observation_spec[GROUP, "observation"].shape[-1]
state_dim = env.observation_spec["state"].shape[-1]
n_actions = env.full_action_spec[GROUP, "action"].space.n
print(f"{args.num_envs} copies x {n_agents} shuttles, observation {obs_dim}, state {state_dim}, {n_actions} actions")

# --- the shared Q-network, masked greedy and epsilon-greedy choices, the mixer -------------------------
q_net = MultiAgentMLP(obs_dim, n_actions, n_agents, centralized=False, share_params=True, depth=2, num_cells=128)
q_values = SafeSequential(
    TensorDictModule(q_net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "action_value")]),
    QValueModule(
        action_value_key=(GROUP, "action_value"),
        action_mask_key=(GROUP, "action_mask"),  # the best action among the allowed ones
        out_keys=[(GROUP, "action"), (GROUP, "action_value"), (GROUP, "chosen_action_value")],
        spec=action_spec,
        action_space=None,
    ),
)
explore = EGreedyModule(
    action_spec,
    eps_init=1.0,
    eps_end=0.05,
    annealing_num_steps=args.frames // 2,
    action_key=(GROUP, "action"),
    action_mask_key=(GROUP, "action_mask"),  # random actions among the allowed ones
)
if args.mixer == "qmix":  # the team's value, monotone in each vehicle's, weighted from the global state
    mix = QMixer(state_shape=(state_dim,), mixing_embed_dim=32, n_agents=n_agents, device="cpu")
    mixer = TensorDictModule(mix, in_keys=[(GROUP, "chosen_action_value"), "state"], out_keys=["chosen_action_value"])
else:  # VDN: the sum of the vehicles' values
    mix = VDNMixer(n_agents=n_agents, device="cpu")
    mixer = TensorDictModule(mix, in_keys=[(GROUP, "chosen_action_value")], out_keys=["chosen_action_value"])

loss_module = QMixerLoss(q_values, mixer, delay_value=True)  # delay_value: TD targets from a target network
loss_module.set_keys(
    action_value=(GROUP, "action_value"),
    local_value=(GROUP, "chosen_action_value"),
    global_value="chosen_action_value",
    action=(GROUP, "action"),
)
loss_module.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
target_update = SoftUpdate(loss_module, eps=0.995)
optimizer = torch.optim.Adam(loss_module.parameters(), lr=5e-4)

collector = Collector(
    env,
    TensorDictSequential(q_values, explore),
    frames_per_batch=args.frames_per_batch,
    total_frames=args.frames,
    device="cpu",
    auto_register_policy_transforms=False,
)
buffer = ReplayBuffer(storage=LazyTensorStorage(args.buffer), sampler=RandomSampler(), batch_size=args.minibatch)

# --- training --------------------------------------------------------------------------------------
start = collected_at = time.time()
collect_seconds, frames = 0.0, 0
for iteration, batch in enumerate(collector):  # [B, T], time last
    collect_seconds += time.time() - collected_at
    frames += batch.numel()
    # One team reward per step: the mixer's value is the team's, so its TD target is too.
    batch.set(("next", "reward"), batch["next", GROUP, "reward"].mean(-2))
    buffer.extend(batch.reshape(-1))
    for _ in range(args.updates):
        loss = loss_module(buffer.sample())["loss"]
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(loss_module.parameters(), 10.0)
        optimizer.step()
        target_update.step()
    explore.step(batch.numel())  # anneal epsilon by the frames collected
    collector.update_policy_weights_()
    mean_return = mean_episode_reward(batch, GROUP)
    print(
        f"iteration {iteration}: frames {frames:6d}, epsilon {explore.eps.item():.2f}, loss {loss.item():8.3f}, "
        f"mean episode reward {mean_return}, collector {frames / collect_seconds:7.0f} frames/s"
    )
    collected_at = time.time()
collector.shutdown()
print(f"trained on {frames} frames in {time.time() - start:.1f} s (collecting {collect_seconds:.1f} s)")


# --- evaluation on the numpy face, with masp's own metrics --------------------------------------------
print_scores(f"{args.mixer.upper()} greedy", greedy(q_net), TASK, args.eval_episodes, args.seed)
