"""CI check of the light core: run in a venv with `pip install .` and no extras, outside the checkout.

It must bring the current gymnasium (>= 1.0) and PettingZoo (>= 1.25), pass PettingZoo's and Gymnasium's
API tests on the paper preset and a 4-shuttle config, render checks included (without the render extra the env
advertises only the modes it can draw), and load no trainer or solver library.
"""

import sys

import gymnasium
import pettingzoo
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test

from masp.envs import shuttle_v0

major = lambda version: tuple(int(part) for part in version.split(".")[:2])  # noqa: E731
assert major(gymnasium.__version__) >= (1, 0), gymnasium.__version__
assert major(pettingzoo.__version__) >= (1, 25), pettingzoo.__version__

FLEET = dict(
    n_shuttles=4,
    grid_size=20,
    demand="poisson",
    poisson_rate=0.4,
    observation="full",
    action_masks=True,
    stay_action=True,
    reward="service",
    reward_sharing="team",
)
for kwargs in ({"preset": "paper"}, {"preset": "paper", "faithful": True}, FLEET):
    parallel_api_test(shuttle_v0.parallel_env(**kwargs), num_cycles=300)
    api_test(shuttle_v0.env(**kwargs), num_cycles=100)
    parallel_seed_test(lambda kwargs=kwargs: shuttle_v0.parallel_env(**kwargs))
max_cycles_test(shuttle_v0)
# made through the registry, so that check_env also makes and renders the env in every mode it advertises
for kwargs in ({"preset": "paper"}, {"preset": "paper", "faithful": True}):
    check_env(gymnasium.make("masp/Shuttle-v0", **kwargs).unwrapped)
modes = shuttle_v0.parallel_env().metadata["render_modes"]
assert modes == ["ansi"], f"the core install has no render extra, yet the env advertises {modes}"

heavy = [m for m in ("torch", "stable_baselines3", "imitation", "ortools", "supersuit", "pandas") if m in sys.modules]
assert not heavy, heavy
print(f"core stack ok: gymnasium {gymnasium.__version__}, pettingzoo {pettingzoo.__version__}")
