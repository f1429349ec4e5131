"""MAPPO's losses and advantages on hand-built tensors: the clipped surrogate on each side of the clip range for
positive and negative advantages, value clipping with its own range, and the update using each range for its
own loss; GAE across a termination and a truncation (its bootstrap folded into the reward)."""

import pytest
import torch
from test_mappo import LineTargets, small_config

from masp.algos.mappo import MAPPO, compute_gae
from masp.algos.mappo.trainer import clipped_policy_loss, value_loss

# -- the clipped surrogate -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ratio", "advantage", "loss", "gradient"),
    [
        # above the range on a positive advantage: clipped at 1.2, no gradient pushes further up
        (1.5, 2.0, -2.4, 0.0),
        # above the range on a negative advantage: not clipped (the move is being undone)
        (1.5, -2.0, 3.0, 2.0),
        # below the range on a positive advantage: not clipped
        (0.5, 2.0, -1.0, -2.0),
        # below the range on a negative advantage: clipped at 0.8, no gradient pushes further down
        (0.5, -2.0, 1.6, 0.0),
        # inside the range: the plain surrogate -ratio * A either way
        (0.9, -2.0, 1.8, 2.0),
        (0.9, 2.0, -1.8, -2.0),
        (1.1, -2.0, 2.2, 2.0),
        (1.1, 2.0, -2.2, -2.0),
    ],
)
def test_the_clipped_surrogate_on_each_side_of_the_range(ratio, advantage, loss, gradient):
    r = torch.tensor([ratio], requires_grad=True)
    value = clipped_policy_loss(r, torch.tensor([advantage]), clip_coef=0.2)
    value.backward()
    assert value.item() == pytest.approx(loss)
    assert r.grad.item() == pytest.approx(gradient)


def test_the_surrogate_is_the_mean_over_samples_and_its_range_is_the_one_given():
    ratios = torch.tensor([0.5, 1.5, 0.85, 1.15])
    advantages = torch.tensor([-2.0, 2.0, -2.0, 2.0])
    # clip 0.1: -min(r A, clip(r, 0.9, 1.1) A) = 1.8, -2.2, 1.8, -2.2
    assert clipped_policy_loss(ratios, advantages, 0.1).item() == pytest.approx(-0.2)
    # clip 0.5: nothing is clipped: -r A = 1.0, -3.0, 1.7, -2.3
    assert clipped_policy_loss(ratios, advantages, 0.5).item() == pytest.approx(-0.65)


# -- the value loss ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "target", "clip", "huber", "loss"),
    [
        # moved 2 up from 0 toward a target of 3, clip 0.5: the clipped value 0.5 is 2.5 short, and counts
        (0.0, 2.0, 3.0, 0.5, None, 0.5 * 2.5**2),
        # the same move past a target of 1: the clipped value 0.5 is nearer, the new value's loss counts
        (0.0, 2.0, 1.0, 0.5, None, 0.5 * 1.0**2),
        # moved 2 down: clipped at -0.5, 3.5 above a target of -4
        (0.0, -2.0, -4.0, 0.5, None, 0.5 * 3.5**2),
        # a wider clip leaves the move as it is
        (0.0, 2.0, 3.0, 5.0, None, 0.5 * 1.0**2),
        # no clipping: half the squared error of the new value
        (0.0, 2.0, 3.0, None, None, 0.5),
        # Huber with delta 1: linear beyond it, |e| - 0.5, on the clipped value's 2.5
        (0.0, 2.0, 3.0, 0.5, 1.0, 2.0),
        (0.0, 2.0, 3.0, None, 1.0, 0.5),
    ],
)
def test_the_value_loss_clips_the_move_from_the_old_value(old, new, target, clip, huber, loss):
    tensors = (torch.tensor([new]), torch.tensor([old]), torch.tensor([target]))
    assert value_loss(*tensors, clip, huber).item() == pytest.approx(loss)


# -- the update uses each range for its own loss ------------------------------------------------------------------


def test_the_update_clips_the_policy_with_clip_coef_and_the_values_with_value_clip_coef():
    """One epoch, one mini-batch, the actor frozen by a critic warm-up update: the losses the update reports
    follow from the hand-set ratios, advantages, old values and targets, with two different clip ranges."""
    config = small_config(
        n_envs=1,
        n_steps=4,
        n_epochs=1,
        n_minibatches=1,
        critic_warmup_updates=1,
        normalize_advantages=False,
        value_normalization=False,
        huber_delta=None,
        clip_coef=0.1,
        value_clip_coef=0.5,
    )
    trainer = MAPPO(LineTargets, config)
    rollout = trainer.collect_rollout()
    trainer.close()
    ratios = torch.tensor([0.5, 1.5, 0.85, 1.15] * 2)
    advantages = torch.tensor([-2.0, 2.0, -2.0, 2.0] * 2)
    with torch.no_grad():
        taken = torch.log_softmax(trainer.actor(rollout.actor_inputs, rollout.masks), -1)
        taken = taken.gather(-1, rollout.actions.unsqueeze(-1)).squeeze(-1)
        values = trainer.critic(rollout.critic_inputs)
    rollout = rollout._replace(
        log_probs=taken - ratios.log(),
        advantages=advantages,
        values=values - 2.0,  # the old values, 2 below the critic's: a move the value clip limits
        returns=values + 1.0,  # the targets, 1 above
    )
    stats = trainer.learn(rollout)
    assert stats["policy_loss"] == pytest.approx(-0.2, rel=1e-5)  # clip 0.1 (0.5 would give -0.65)
    assert stats["clip_fraction"] == 1.0  # every ratio is more than 0.1 from 1 (none more than 0.5)
    # the clipped value: old + 0.5 = critic - 1.5, 2.5 below the target (clip 0.1 would leave it 2.9 below)
    assert stats["value_loss"] == pytest.approx(0.5 * 2.5**2, rel=1e-5)


# -- GAE ----------------------------------------------------------------------------------------------------------


def test_gae_across_a_termination_and_a_truncation_by_hand():
    """Two env copies, four steps, gamma 0.5, lambda 0.5. Copy 0 terminates with transition 1; copy 1 is cut by
    the time limit with transition 2, the critic's value of its last state (4.0) folded into that reward as
    gamma * 4.0 = 2.0 by the rollout. Both carry on into a new episode, bootstrapped by last_values."""
    gamma = lam = 0.5
    rewards = torch.tensor([[1.0, 0.0], [2.0, 0.0], [0.0, 1.0 + 2.0], [1.0, 1.0]])
    values = torch.tensor([[1.0, 1.0], [1.0, 1.0], [2.0, 2.0], [2.0, 0.0]])
    dones = torch.tensor([[False, False], [True, False], [False, True], [False, False]])
    last_values = torch.tensor([4.0, 2.0])
    advantages = compute_gae(rewards, values, dones, last_values, gamma, lam)
    # copy 0: t3: 1 + 0.5*4 - 2 = 1;  t2: 0 + 0.5*2 - 2 = -1, A = -1 + 0.25*1 = -0.75
    #         t1 (terminal): 2 - 1 = 1, nothing flows back across it;  t0: 1 + 0.5*1 - 1 = 0.5, A = 0.5 + 0.25*1 = 0.75
    # copy 1: t3: 1 + 0.5*2 - 0 = 2;  t2 (cut, bootstrap in the reward): 3 - 2 = 1
    #         t1: 0 + 0.5*2 - 1 = 0, A = 0 + 0.25*1 = 0.25;  t0: 0 + 0.5*1 - 1 = -0.5, A = -0.5 + 0.25*0.25 = -0.4375
    expected = torch.tensor([[0.75, -0.4375], [1.0, 0.25], [-0.75, 1.0], [1.0, 2.0]])
    assert torch.allclose(advantages, expected)


def test_gae_with_lambda_one_is_the_discounted_return_and_with_lambda_zero_the_td_error():
    rewards = torch.tensor([1.0, -2.0, 0.5, 3.0])
    values = torch.tensor([0.3, -0.1, 0.7, 1.2])
    dones = torch.tensor([False, False, True, False])
    last_value, gamma = torch.tensor(0.9), 0.8
    monte_carlo = compute_gae(rewards, values, dones, last_value, gamma, 1.0)
    returns = [1.0 + gamma * (-2.0 + gamma * 0.5), -2.0 + gamma * 0.5, 0.5, 3.0 + gamma * 0.9]
    assert torch.allclose(monte_carlo + values, torch.tensor(returns))
    td = compute_gae(rewards, values, dones, last_value, gamma, 0.0)
    next_values = torch.tensor([-0.1, 0.7, 0.0, 0.9])  # 0 after the termination
    assert torch.allclose(td, rewards + gamma * next_values - values)
