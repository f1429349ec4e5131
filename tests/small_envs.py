"""Small envs several test files share."""

# Two shuttles, three requests at t = 0 on a 5x5 grid: a random fleet serves most of them late
# within the 30-step limit, a trained one drives to them.
SMALL_FLEET = dict(
    n_shuttles=2,
    grid_size=5,
    capacity=2,
    start_cells=[[1, 1], [3, 3]],
    demand="poisson",
    initial_requests=3,
    poisson_rate=0.0,
    max_cycles=30,
    observation="full",
    max_waiting_observed=3,
    max_onboard_observed=2,
    action_masks=True,
    stay_action=True,
    guidance="off",
    reward="service",
    reward_sharing="team",
)
