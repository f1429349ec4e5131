"""Everything that decides actions, floor by floor (docs/architecture.md): the DARP solvers (``darp``), the
planners, what cloning is made of, the SB3 glue, and one package (or module) per learner."""
