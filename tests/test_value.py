"""The value-guided dispatcher (masp.algos.value): its features, its TD targets, its myopic limit, its files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from masp.algos.planners.heuristics import DROPOFF, PICKUP, Stop
from masp.algos.planners.registry import PLANNER_ENV, make_planner
from masp.algos.value.config import ADPConfig
from masp.algos.value.dispatcher import ValueDispatcher
from masp.algos.value.features import FEATURES, FeatureMaker
from masp.algos.value.model import ValueFunction, ValueNet, load_model, save_model
from masp.algos.value.training import Replay, n_step_costs, step_cost, td_targets
from masp.core.episode import play_episode
from masp.data import data_path
from masp.envs import shuttle_v0
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.types import ONBOARD, SERVED, WAITING, EpisodeState, Passenger, Shuttle


def _hand_made_world() -> tuple[EpisodeState, Passenger, Passenger]:
    """fleet_n4's grid at t = 10: shuttle 0 at (2, 2) carries q to (2, 5); p waits at (4, 2) for (4, 6)."""
    q = Passenger(0, (2, 0), (2, 5), 3, status=ONBOARD, pickup_time=5, shuttle=0)
    p = Passenger(1, (4, 2), (4, 6), 9, status=WAITING)
    shuttles = [Shuttle(0, 2, 2, 0, onboard=[q]), Shuttle(1, 7, 2, 0), Shuttle(2, 2, 7, 0), Shuttle(3, 7, 7, 0)]
    return EpisodeState(t=10, passengers=[q, p], shuttles=shuttles, waiting=[p], next_release=2), q, p


def test_the_features_of_a_hand_made_post_decision_state():
    world, q, p = _hand_made_world()
    maker = FeatureMaker(build_config(task="fleet_n4"))  # capacity 4, 4 + 0.4 x 100 requests, 200 steps
    route = [Stop(q, DROPOFF), Stop(p, PICKUP), Stop(p, DROPOFF)]  # (2,5) at 13, (4,2) at 18, (4,6) at 22
    (row,) = maker.rows(world, [world.shuttles[0]], [route])
    # from (4, 6): 7 steps to shuttle 1, 3 to shuttle 2, 4 to shuttle 3
    expected = {
        "free_in": 12 / 20,
        "end_x": 4 / 9 - 0.5,
        "end_y": 6 / 9 - 0.5,
        "end_remoteness": (2.5 + 2.7) / 20,  # mean |4 - X| and |6 - Y| over X, Y uniform on 0..9
        "stops": 3 / 4,
        "pickups": 1 / 4,
        "onboard": 1 / 4,
        "demand_left": 0.4 * 90 / 44,
        "demand_after_free": 0.4 * 78 / 44,
        "clock": 10 / 200,
        "nearest_other": 3 / 20,
        "mean_other": (7 + 3 + 4) / 3 / 20,
        "open_requests": 2 / 16,  # p waiting, q aboard; 4 vehicles of 4 seats
    }
    assert list(expected) == list(FEATURES)
    np.testing.assert_allclose(row, list(expected.values()), rtol=1e-6)
    (idle,) = maker.rows(world, [world.shuttles[1]], [[]])  # an idle vehicle: free now, where it is
    assert idle[FEATURES.index("free_in")] == 0 and idle[FEATURES.index("end_x")] == pytest.approx(7 / 9 - 0.5)


def test_the_step_cost_counts_the_passengers_made_and_not_yet_dropped_off():
    world, q, _ = _hand_made_world()
    assert step_cost(world, 10) == 2
    q.status, q.dropoff_time = SERVED, 11  # dropped off during step 10: it still cost that step
    assert step_cost(world, 10) == 2 and step_cost(world, 11) == 1
    assert step_cost(world, 8) == 1  # p was made at 9


def test_the_n_step_costs_and_td_target_of_a_toy_transition():
    cost_n, nexts = n_step_costs([3, 2, 1], 2)
    assert cost_n.tolist() == [5, 3, 1] and nexts.tolist() == [2, -1, -1]
    # from the first step: 5 passenger-steps, then the next decision's best plan scores 7; the plan chosen
    # had counted 4 of them; the second step's episode ends within its two steps: nothing to bootstrap
    targets = td_targets(
        torch.tensor([5.0, 3.0]),
        torch.tensor([[10.0, 7.0], [math.inf, 1.0]]),
        torch.tensor([True, False]),
        torch.tensor([4.0, 2.0]),
    )
    assert targets.tolist() == [8.0, 1.0]


def test_the_replay_bootstraps_each_decision_from_the_one_n_steps_later():
    from masp.algos.value.dispatcher import Decision

    vehicles, width = 2, len(FEATURES)
    decisions = [
        Decision(t, np.array([10.0 * t, 10.0 * t + 1]), np.full((2, vehicles, width), t, np.float32), 1, 2)
        for t in range(3)
    ]
    replay = Replay(size=4, plans=2, vehicles=vehicles)
    replay.add_episode(decisions, [1, 1, 1], n=1)
    assert replay.next[:3].tolist() == [1, 2, -1] and replay.chosen_remaining[:3].tolist() == [1, 11, 21]
    replay.add_episode(decisions, [1, 1, 1], n=1)  # wraps: slots 3, 0, 1; decision count 3 bootstraps from 4
    assert replay.next[3] == 4 and replay.next[0] == 5 and replay.next[1] == -1
    batch = replay.sample(np.random.default_rng(0), 64)
    has = batch["has_next"]
    # the bootstrapping decision is the next step's: its features are one more than the chosen plan's
    assert torch.all(batch["next_rows"][has][:, 0, 0, 0] == batch["rows"][has][:, 0, 0] + 1)


def _actions(policy, seed: int, task: str = "fleet_n4") -> list[dict]:
    env = shuttle_v0.parallel_env(task=task, **PLANNER_ENV)
    actions: list[dict] = []
    play_episode(env, policy, seed=seed, on_step=lambda step: actions.append(step.actions))
    return actions


def test_with_the_value_at_zero_or_constant_the_dispatcher_takes_reinsert_6s_actions():
    myopic = _actions(make_planner("reinsert_6"), 7_000_003)
    assert _actions(ValueDispatcher(ValueFunction.zero(), orders=6), 7_000_003) == myopic
    constant = ValueNet((8,))
    torch.nn.init.constant_(constant.body[-1].bias, 3.0)  # every vehicle valued the same: no choice changes
    assert _actions(ValueDispatcher(ValueFunction.of(constant), orders=6), 7_000_003) == myopic
    # a value that prices being busy late moves requests between vehicles
    assert _actions(ValueDispatcher(ValueFunction.of(_busy_value()), orders=6), 7_000_003) != myopic


def _busy_value() -> ValueNet:
    """A value that prices being busy late."""
    busy = ValueNet((1,))
    with torch.no_grad():
        busy.body[0].weight.zero_()
        busy.body[0].weight[0, FEATURES.index("free_in")] = 1.0
        busy.body[-1].weight.fill_(1.0)
    return busy


def test_with_the_exact_plan_and_the_value_at_zero_the_dispatcher_is_rolling_exact_re_planning_every_step():
    seeds = range(7_000_000, 7_000_012)
    exact = [_actions(make_planner("rolling_exact", markov=True), seed, "corrected") for seed in seeds]
    off = ValueDispatcher(ValueFunction.zero(), orders=6, exact_plan=True)
    assert [_actions(off, seed, "corrected") for seed in seeds] == exact
    # without the exact plan, 6 insertion orders are another dispatcher on these episodes
    assert [_actions(ValueDispatcher(ValueFunction.zero(), orders=6), seed, "corrected") for seed in seeds] != exact
    busy = ValueDispatcher(ValueFunction.of(_busy_value(), weight=20.0), orders=6, exact_plan=True)
    assert [_actions(busy, seed, "corrected") for seed in seeds] != exact  # the value picks other plans
    env = shuttle_v0.parallel_env(task="fleet_n4", **PLANNER_ENV)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^adp: exact_plan re-plans one shuttle; this env has 4$"):
        off.reset(env, 0)


def test_the_numpy_value_is_the_torch_nets_and_a_model_file_round_trips(tmp_path):
    torch.manual_seed(0)
    net = ValueNet((16, 8), scale=50.0)
    torch.nn.init.normal_(net.body[-1].weight)
    rows = np.random.default_rng(0).normal(size=(5, len(FEATURES))).astype(np.float32)
    expected = net(torch.from_numpy(rows)).detach().numpy() * 50.0
    np.testing.assert_allclose(ValueFunction.of(net)(rows), expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ValueFunction.of(net, weight=0.5)(rows), expected / 2, rtol=1e-5, atol=1e-6)
    save_model(tmp_path / "v.pt", net, {"orders": 3})
    loaded, settings = load_model(tmp_path / "v.pt")
    assert settings == {"orders": 3} and ValueDispatcher.load(tmp_path / "v.pt").orders == 3
    np.testing.assert_allclose(ValueFunction.of(loaded)(rows), expected, rtol=1e-5, atol=1e-6)
    torch.save({"state_dict": net.state_dict()}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="is not an ADP value model"):
        load_model(tmp_path / "other.pt")


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"orders": 0}, r"^adp\.orders must be an integer in \[1, 64\], got 0$"),
        ({"exact_plan": "yes"}, r"^adp\.exact_plan must be True or False, got 'yes'$"),
        ({"epsilon_start": 1.5}, r"^adp\.epsilon_start must be a finite number in \[0, 1\], got 1.5$"),
        ({"hidden": [0]}, r"^adp\.hidden must be a list of integers >= 1, got \[0\]$"),
        ({"replay_size": 10**9}, r"^adp\.replay_size must be .*decisions one replay buffer holds\), got 1000000000$"),
        ({"val_seed": 20_000_010}, r"^adp\.train_seed's block 20000000\.\. overlaps adp\.val_seed's 20000010\.\."),
    ],
)
def test_a_bad_config_field_is_refused_in_one_line(options, message):
    with pytest.raises(ValueError, match=message) as caught:
        ADPConfig(**options)
    assert "\n" not in str(caught.value)


def test_a_config_file_is_checked_before_training(tmp_path):
    from masp.train import check_config

    assert check_config("configs/adp_fleet_n4.yaml") == "adp"
    bad = tmp_path / "bad.yaml"
    bad.write_text("trainer: adp\nenv: {task: fleet_n4}\nadp: {episodes: 10, learning_rat: 0.1}\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: unknown adp option\(s\): learning_rat$"):
        check_config(bad)
    too_big = r"^adp.replay_size=2000000, adp.orders=64: the ADP replay buffer .* limit of 2 GiB"
    with pytest.raises(ValueError, match=too_big):
        Replay(size=2_000_000, plans=64, vehicles=1000)


def test_the_dispatcher_refuses_a_road_network_in_one_line():
    env = shuttle_v0.parallel_env(task="network_n8")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="plays on the grid only"):
        ValueDispatcher(ValueFunction.zero()).reset(env, 0)


def test_a_short_run_writes_its_curves_summary_and_a_model_the_evaluator_loads(tmp_path):
    from masp.algos.value.training import train_adp
    from masp.eval.methods import ONLINE

    config = ADPConfig(
        episodes=2, val_episodes=1, eval_every=1, warmup=1, updates_per_episode=2, batch_size=8, replay_size=500
    )
    path = train_adp(config, {"task": "fleet_n4"}, tmp_path, progress=False)
    assert path == tmp_path / "adp_value.pt" and (tmp_path / "adp_last.pt").exists()
    curves = (tmp_path / "adp_curves.csv").read_text().splitlines()
    assert curves[0].startswith("episode,epsilon,loss,val_w_iv,vs_value_off") and len(curves) == 1 + 3
    summary = json.loads((tmp_path / "adp_summary.json").read_text())
    assert summary["updates"] == 4 and summary["config"]["episodes"] == 2
    dispatcher = ONLINE["adp"][0]({"path": str(path)})
    assert dispatcher.orders == 6 and ONLINE["adp"][1] == PLANNER_ENV


def test_the_shipped_model_loads_by_name_and_plays_an_episode():
    from masp.eval import episodes_from_seeds, evaluate

    episode = episodes_from_seeds(1, 100_000)
    (row,) = evaluate(["adp:pretrained:fleet_n4"], {"task": "fleet_n4"}, episode, progress=False)
    assert row["served"] == row["requests"] > 0
    assert ValueDispatcher.load(data_path("pretrained/adp_fleet_n4.pt")).value.weight == 0.5  # chosen on validation
    unknown = r"no pretrained adp model 'fleet_n16'; shipped: .*adp:pretrained:adp_fleet_n4"
    with pytest.raises(ValueError, match=unknown):
        evaluate(["adp:pretrained:fleet_n16"], {"task": "fleet_n4"}, episodes_from_seeds(1), progress=False)
