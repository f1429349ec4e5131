"""What behaviour cloning and DAgger are made of: ``recording`` (episodes a policy drives while an expert
labels every step, and the expert planners), ``fitting`` (fitting any policy that gives action
log-probabilities to those labels, and the DAgger loop). GAIL's bc and dagger stages and MAPPO's warm start
both build on them."""
