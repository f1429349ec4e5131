"""Tests for masp.algos.gail.demonstrations: recording, the on-disk format, the published formats, the keyboard
recorder."""

from __future__ import annotations

import json
import warnings

import h5py
import numpy as np
import pytest
from imitation.data.types import TrajectoryWithRew

from masp.algos.cloning.recording import make_expert
from masp.algos.gail.demonstrations import (
    import_published,
    load_demonstrations,
    play,
    record_expert,
    rollout_policy,
    save_demonstrations,
)
from masp.envs import ShuttleGymEnv

PAPER = {"preset": "paper", "faithful": True}
STAY = {"stay_action": True}


@pytest.fixture(scope="module")
def nearest_demos():
    return record_expert(PAPER, "nearest", 4, seed=3)


def test_record_expert_pairs_each_action_with_the_observation_it_was_taken_in(nearest_demos):
    # Replay the actions in one env instance, as recorded (the faithful env carries state across resets).
    env = ShuttleGymEnv(**PAPER)
    for episode, traj in enumerate(nearest_demos):
        assert isinstance(traj, TrajectoryWithRew)
        assert len(traj.obs) == len(traj.acts) + 1 == len(traj.rews) + 1 == len(traj.infos) + 1
        obs, _ = env.reset(seed=3 + episode)
        for k, action in enumerate(traj.acts):
            np.testing.assert_array_equal(obs, traj.obs[k])
            obs, reward, terminated, _, _ = env.step(int(action))
            assert reward == pytest.approx(traj.rews[k])
        np.testing.assert_array_equal(obs, traj.obs[-1])
        assert traj.terminal == terminated and terminated
        assert traj.infos[-1]["episode"]["metrics"]["served"] == 6


def test_record_expert_is_seeded_and_rejects_unknown_experts(nearest_demos):
    again = record_expert(PAPER, "nearest", 4, seed=3)
    assert all(np.array_equal(a.acts, b.acts) for a, b in zip(nearest_demos, again))
    with pytest.raises(ValueError, match="unknown planner 'oracle'"):
        record_expert(PAPER, "oracle", 1, seed=0)


class Stay:
    name = "stay"

    def reset(self, env, seed=None):
        self.env = env

    def act(self, observations, infos):
        return {agent: 3 for agent in observations}


def test_with_an_executor_the_executor_drives_and_the_expert_labels():
    env_kwargs = {"guidance": "off", "stay_action": True, "max_cycles": 20}
    (traj,) = rollout_policy(env_kwargs, make_expert("nearest"), 1, seed=4, executor=Stay())
    (alone,) = record_expert(env_kwargs, "nearest", 1, seed=4)
    assert len(traj.acts) == 20 and not traj.terminal  # nobody moved, so nobody was served in time
    np.testing.assert_array_equal(traj.obs[:, 4:6], np.repeat(traj.obs[:1, 4:6], 21, axis=0))  # x, y never change
    assert traj.acts[0] == alone.acts[0] != 3  # the stored label is the expert's, taken in the same state
    assert (traj.acts != 3).all()  # the expert always wants to go somewhere: it never chose to stay


def test_save_load_round_trip(tmp_path, nearest_demos):
    path = save_demonstrations(tmp_path / "demo", nearest_demos, {"env": PAPER, "expert": "nearest"})
    assert path.name == "demo.npz" and (tmp_path / "demo.json").exists()
    loaded, metadata = load_demonstrations(tmp_path / "demo.npz", PAPER)
    assert metadata["observation_size"] == 11 and metadata["n_actions"] == 3 and metadata["expert"] == "nearest"
    assert metadata["n_transitions"] == sum(len(t.acts) for t in nearest_demos)
    for a, b in zip(nearest_demos, loaded):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.acts, b.acts)
        np.testing.assert_array_equal(a.rews, b.rews)
        assert a.terminal == b.terminal
        assert b.infos[-1]["episode"]["metrics"]["served"] == a.infos[-1]["episode"]["metrics"]["served"]


def test_load_rejects_another_env(tmp_path, nearest_demos):
    save_demonstrations(tmp_path / "demo", nearest_demos, {"env": PAPER})
    with pytest.raises(ValueError, match="observations of size 11, but the target env observes 80"):
        load_demonstrations(tmp_path / "demo", {"observation": "full"})
    with pytest.raises(ValueError, match=r"another env config.*stale_guidance_after_reset"):
        load_demonstrations(tmp_path / "demo", {"preset": "paper"})


def test_load_rejects_corrupt_truncated_or_incomplete_files(tmp_path, nearest_demos):
    path = save_demonstrations(tmp_path / "demo", nearest_demos, {"env": PAPER})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_demonstrations(path)
    save_demonstrations(tmp_path / "demo", nearest_demos, {"env": PAPER})
    sidecar = json.loads((tmp_path / "demo.json").read_text())
    (tmp_path / "demo.json").write_text(json.dumps({**sidecar, "n_trajectories": 3}))
    with pytest.raises(ValueError, match="do not match"):
        load_demonstrations(path)
    (tmp_path / "demo.json").unlink()
    with pytest.raises(ValueError, match=r"the sidecar of demo\.npz, .*demo\.json does not exist"):
        load_demonstrations(path)
    with pytest.raises(ValueError, match="does not exist"):
        load_demonstrations(tmp_path / "nothing.npz")


def test_a_failed_save_keeps_the_file_already_written(tmp_path, nearest_demos):
    save_demonstrations(tmp_path / "demo", nearest_demos, {"env": PAPER})
    bad = TrajectoryWithRew(
        obs=nearest_demos[0].obs,
        acts=nearest_demos[0].acts,
        terminal=True,
        rews=nearest_demos[0].rews,
        infos=np.array([{"x": object()}] * len(nearest_demos[0].acts)),
    )
    with pytest.raises(TypeError):
        save_demonstrations(tmp_path / "demo", [bad], {"env": PAPER})
    loaded, _ = load_demonstrations(tmp_path / "demo", PAPER)
    assert len(loaded) == len(nearest_demos)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.json", "demo.npz"]  # no temp files left


# -- the published formats (fixtures written here; no published data is available) ---------------


def published_episode(rng: np.random.Generator, steps: int) -> dict:
    """An episode as the published recorder stored it: states == next_states (the post-action
    observation) and dims 7-10 equal to the shuttle position (the older env's observation)."""
    states = rng.random((steps, 11)).astype(np.float32)
    states[:, 7:9] = states[:, 4:6]
    states[:, 9:11] = states[:, 4:6]
    dones = np.zeros(steps, bool)
    dones[-1] = True
    return {
        "states": states,
        "actions": rng.integers(0, 3, steps).astype(np.int32),
        "rewards": np.full(steps, -0.3, np.float32),
        "next_states": states.copy(),
        "dones": dones,
    }


def test_import_published_hdf5_folder_warns_and_realigns(tmp_path):
    rng = np.random.default_rng(0)
    episodes = [published_episode(rng, n) for n in (5, 7)]
    for i, ep in enumerate(episodes):
        with h5py.File(tmp_path / f"expert_data_{i}.h5", "w") as f:
            group = f.create_group("trajectory_1")
            for key, value in ep.items():
                group.create_dataset(key, data=value)
    with pytest.warns(UserWarning) as caught:
        trajs = import_published(tmp_path)
    messages = " ".join(str(w.message) for w in caught)
    assert "shifted by one step" in messages and "dims 7-10" in messages
    assert [len(t.acts) for t in trajs] == [5, 7]
    np.testing.assert_array_equal(trajs[0].obs[:-1], episodes[0]["states"])  # the published pairing
    np.testing.assert_array_equal(trajs[0].acts, episodes[0]["actions"])

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        realigned = import_published(tmp_path / "expert_data_1.h5", realign=True)
    assert not any("shifted" in str(w.message) for w in caught)
    assert any("dims 7-10" in str(w.message) for w in caught)
    (traj,) = realigned
    # Action i + 1 was taken in the observation recorded after action i.
    np.testing.assert_array_equal(traj.acts, episodes[1]["actions"][1:])
    np.testing.assert_array_equal(traj.obs, episodes[1]["states"])
    assert len(traj.obs) == len(traj.acts) + 1


def test_import_published_npz_splits_episodes_at_dones(tmp_path):
    rng = np.random.default_rng(1)
    episodes = [published_episode(rng, n) for n in (4, 6, 3)]
    arrays = {
        new: np.concatenate([ep[old] for ep in episodes])
        for new, old in [
            ("observations", "states"),
            ("actions", "actions"),
            ("rewards", "rewards"),
            ("next_observations", "next_states"),
            ("dones", "dones"),
        ]
    }
    np.savez(tmp_path / "expert_demonstration.npz", **arrays)
    with pytest.warns(UserWarning) as caught:
        trajs = import_published(tmp_path / "expert_demonstration.npz")
    assert any("shifted by one step" in str(w.message) for w in caught)
    assert [len(t.acts) for t in trajs] == [4, 6, 3]
    arrays["dones"][-1] = False
    np.savez(tmp_path / "cut.npz", **arrays)
    with pytest.raises(ValueError, match="no done flag"):
        import_published(tmp_path / "cut.npz")
    with pytest.raises(ValueError, match=r"expected a \.h5 file"):
        (tmp_path / "x.csv").write_text("")
        import_published(tmp_path / "x.csv")


# -- the keyboard recorder --------------------------------------------------------------------


def test_play_records_keystrokes_in_the_demonstration_format(tmp_path):
    (expert,) = record_expert(STAY, "nearest", 1, seed=7)
    letters = {0: "w", 1: "a", 2: "d", 3: "s"}
    keys = ["x"] + [letters[int(a)] for a in expert.acts] + ["d", "q"]  # a bad key, episode 1, then quit
    screens: list[str] = []
    trajs = play(
        STAY,
        tmp_path / "human",
        n_episodes=3,
        seed=7,
        read_key=iter(keys).__next__,
        write=lambda text: screens.append(str(text)),
    )
    assert len(trajs) == 1
    np.testing.assert_array_equal(trajs[0].acts, expert.acts)
    np.testing.assert_array_equal(trajs[0].obs, expert.obs)
    assert any("unknown key 'x'" in s for s in screens)
    assert any("t=0" in s for s in screens)  # the ansi rendering was shown
    assert screens[-1].startswith("quit: 1 episode(s) recorded")
    loaded, metadata = load_demonstrations(tmp_path / "human", STAY)
    assert metadata["expert"] == "human" and len(loaded) == 1
    np.testing.assert_array_equal(loaded[0].acts, expert.acts)


def test_play_without_stay_action_refuses_s(tmp_path):
    screens: list[str] = []
    trajs = play(PAPER, tmp_path / "human", 1, 0, read_key=iter(["s", "q"]).__next__, write=screens.append)
    assert trajs == [] and any("unknown key 's'" in str(s) for s in screens)
    assert not (tmp_path / "human.npz").exists()
