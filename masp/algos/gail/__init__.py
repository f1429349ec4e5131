"""GAIL -> PPO routing of one shuttle (Kim & Dimitrijevic 2026, §5.2 and Table 1), with imitation + SB3.

One SB3 PPO model is the generator of the GAIL stages and the learner of the PPO stages, so the
weights learnt by imitation are the ones PPO refines. A run is a list of stages, each with its own
hyper-parameters; ``configs/paper.yaml`` is Table 1.

What differs from the published scripts (docs/published-env.md), and why:

* Every stage's hyper-parameters take effect. The published ``RL.py`` passed ``learning_rate`` to
  ``PPO.load``, which SB3 overrides with the saved schedule at every update; here each stage sets
  ``lr_schedule`` (what SB3 reads), ``clip_range`` as a schedule, ``ent_coef``, ``batch_size``,
  ``n_epochs``, ``gamma``/``gae_lambda``, and rebuilds the rollout buffer for its ``n_steps``.
  ``progress.json`` records the values the model really used (the optimizer's lr after the stage's
  updates, the rollout buffer's size, ...), so this can be checked after the fact.
* Seeds everywhere: the model, the discriminator, the demonstrations and every env copy are seeded
  from ``config.seed``. Each stage starts by re-seeding (``seed + 1000 * stage``) and resetting the
  envs, so a stage depends only on the weights it starts from: resuming from a stage checkpoint gives
  the same weights as an uninterrupted run.
* Demonstrations pair each action with the observation it was taken in (the published ones are
  shifted by one step; see ``demonstrations.import_published``).
* ``gail.fixed_horizon``: GAIL's reward ``-log(1 - D)`` is always positive, so with episodes that end
  when the work is done, the generator is paid for *not* finishing, and the episode length itself tells
  the discriminator which data is the expert's (imitation's "variable horizon" warning). With
  ``fixed_horizon: true`` every GAIL episode lasts exactly ``gail.horizon`` steps: after the real end
  the env sits in an absorbing state (``seals.util.AbsorbAfterDoneWrapper``: the last observation,
  reward 0) until a ``TimeLimit`` cuts it, and expert trajectories are padded the same way (last
  observation repeated, uniformly random actions, so the discriminator cannot use the action there).
  PPO stages always run the plain env. The published GAIL ran with ``allow_variable_horizon=True``,
  which is what ``fixed_horizon: false`` reproduces.

* ``algo: bc`` stages clone the demonstrations into the model (actor by likelihood, critic on the
  discounted returns) before GAIL or PPO; with ``expert.noise`` the expert's episodes are recorded
  with randomly perturbed executed actions (DART), so the clone has seen recoveries. The corrected
  env with the full observation needs this warm start (``configs/corrected_full.yaml``).
* ``algo: dagger`` stages continue the clone with DAgger rounds: the policy drives, the expert planner
  labels the states it reaches, and the policy is cloned again on all data so far. The expert must act
  on the present state only (``nearest``, ``reinsert``, ``rolling_exact``): a planner that keeps its own
  routes (``dispatch``) gives labels that depend on a history the learner never had, and DAgger with it
  made the clone worse (W+IV 28.5 -> 39.3 on 100 episodes).

Reading order, one module at a time: ``config`` (the sections of a run's config) -> ``wrappers`` (the env
copies) -> ``demonstrations`` (the expert's trajectories: recorded, saved, loaded, imported) -> ``model`` (the
PPO model, the discriminator, a stage's hyper-parameters) -> ``stages`` (the cloning stages and the
per-rollout monitor) -> ``resume`` -> ``training`` (``train``: the stage loop, the final save and the
evaluation). The trained model is evaluated behind the policy contract by ``masp.algos.sb3.policy``.
"""
