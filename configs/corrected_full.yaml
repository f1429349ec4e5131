# The corrected env (faithful: false: the published env's bugs fixed), the full observation in the
# shuttle's heading frame instead of the 11-value summary, no BFS guidance restricting moves, a stay
# action, and the "service" reward (minus 0.1 per passenger per step spent waiting or riding: the
# return is minus the total passenger time, i.e. the W+IV objective itself).
#
# Imitation of a planner that beats nearest-neighbour: the reinsertion dispatcher (cheapest insertion
# of every open request, rebuilt at every step). It keeps no plan, so it can label any state: a
# behaviour-cloning stage on its episodes (recorded with 20% random executed actions, the labels
# still the expert's: DART), then DAgger rounds in which the policy drives and the expert labels.
#
# What did not work here (100 evaluation episodes each, W+IV; nearest-neighbour 22.8 on them):
# * GAIL from scratch never got started: after 200k steps the discriminator told the data apart 94%
#   of the time and the policy served 0.05 of 6 passengers. PPO from scratch: W+IV 50 after 1M steps.
# * Cloning the route-keeping insertion dispatcher: 28.5; DAgger with it made it worse (39.3): its
#   labels depend on routes it made earlier, which the learner's states do not show.
# * Cloning nearest-neighbour with DAgger: 23.05 (its expert 22.83); PPO fine-tuning on top made it
#   worse at gamma 0.99 (23.4: less riding, more waiting) and did not help at gamma 0.999 (23.2).
# * Cloning rolling-horizon exact re-planning (21.5): 25.6; its decisions are too hard to fit.
# * In grid axes (observation_frame: grid) or with onboard passengers in boarding order the clones
#   were 1-2 W+IV worse: the heading frame and a nearest-first order make the expert's rule simpler.
# So there are no PPO stages: they only moved the policy away from its expert.
env:
  observation: full
  observation_frame: heading
  guidance: "off"
  stay_action: true
  reward: service
seed: 0
n_envs: 16
expert:
  policy: reinsert
  n_episodes: 600
  noise: 0.2
policy:
  net_arch: [256, 256]  # [128, 128] tanh fitted nearest-neighbour's actions 97%, [256, 256] relu 99.4%
  activation: relu
stages:
  - {algo: bc, n_epochs: 80, batch_size: 512, learning_rate: 1.0e-3}
  - {algo: dagger, n_epochs: 15, batch_size: 512, learning_rate: 5.0e-4, dagger_rounds: 8, dagger_episodes: 300}
eval:
  n_episodes: 100
  seed: 1000000
  deterministic: true
torch_threads: 1
