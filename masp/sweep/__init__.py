"""``masp sweep --config X.yaml``: one training config run over a grid or a random search, on Ray Tune.

A sweep config names a base training config (or several: ``base`` as a list sweeps over them) and the
fields to vary, as dotted paths into it (``env.poisson_rate``, ``mappo.actor_lr``, ``trainer``)::

    base: mappo_n2
    overrides: {pretrain: null, mappo.total_timesteps: 500}   # every trial
    grid: {mappo.actor_lr: [1.0e-4, 1.0e-3]}                  # every combination
    search: {mappo.ent_coef: {loguniform: [1.0e-4, 1.0e-2]}}  # sampled, num_samples times
    seeds: [0, 1]                                             # the trainer's seed field, swept too
    evaluation: {episodes: 100, seed: 1000000, methods: [dispatch]}

Each trial trains one config (``masp.train.train_from_yaml``) and scores the model with masp's evaluator
(``masp.eval.evaluate`` and ``write_report``, as ``masp evaluate`` does) on seeded episodes, then reports the
metrics with its run folder as a Tune checkpoint. Tune does the rest: scheduling trials on the cluster's
resources, retrying failures, copying checkpoints to ``storage_path``, and resuming an interrupted sweep
(``Tuner.restore``) without redoing a finished trial. The gathered results are written by
``masp.sweep.results``.

Every trial's config is built and checked before Ray starts, so a bad field fails in a second.

The modules: ``config`` (the sweep config, its trials and search space), ``run`` (the trial, the tuner,
``run_sweep``), ``results`` (the gathered results).
"""
