import dataclasses

import numpy as np
import pytest
import torch

from bonus_her.agent.ddpg import DDPG, actor_loss, clipped_target
from bonus_her.agent.episodes import Transitions
from bonus_her.agent.normalizer import Normalizer
from bonus_her.study.config import TrainConfig


# gamma = 1 - 1/60: the lower bound -1/(1-gamma) is -60. Unclipped targets: 0 + gamma * 0.5,
# -1 + gamma * -10, 5 + 0, -20 + gamma * -60: above 0, inside, above 0, below -60.
GAMMA = 1 - 1 / 60
REWARD = torch.tensor([[0.0], [-1.0], [5.0], [-20.0]])
NEXT_Q = torch.tensor([[0.5], [-10.0], [0.0], [-60.0]])
UNCLIPPED = [GAMMA * 0.5, -1.0 - GAMMA * 10.0, 5.0, -20.0 - GAMMA * 60.0]


@pytest.mark.parametrize("clip_return, clip_pos_returns, expected", [
    (True, True, [0.0, UNCLIPPED[1], 0.0, -60.0]),
    (True, False, [UNCLIPPED[0], UNCLIPPED[1], 5.0, -60.0]),
    (False, True, [0.0, UNCLIPPED[1], 0.0, UNCLIPPED[3]]),
    (False, False, UNCLIPPED),
])
def test_each_clip_switch_bounds_its_own_side_of_the_target(clip_return, clip_pos_returns, expected):
    """baselines' clip_range = (-clip_return, 0 if clip_pos_returns else inf), with
    clip_return = 1/(1-gamma) under --clip_return and inf without."""
    target = clipped_target(REWARD, NEXT_Q, GAMMA, clip_return, clip_pos_returns)
    np.testing.assert_allclose(target.squeeze(-1).numpy(), np.array(expected, np.float32), rtol=1e-6)


def test_both_clip_switches_on_is_one_clamp_to_minus_horizon_and_zero():
    """Bit for bit the clamp that every committed clipped training used."""
    target = clipped_target(REWARD, NEXT_Q, GAMMA, True, True)
    assert torch.equal(target, torch.clamp(REWARD + GAMMA * NEXT_Q, -1.0 / (1.0 - GAMMA), 0.0))


def test_actor_loss_adds_the_action_l2_penalty():
    q = torch.tensor([[-2.0], [-4.0]])
    pi = torch.tensor([[0.5, -0.5], [1.0, 0.0]])
    expected = 3.0 + 1.0 * np.mean(np.square(pi.numpy() / 1.0))
    assert np.isclose(actor_loss(q, pi, max_u=1.0, action_l2=1.0).item(), expected)
    assert np.isclose(actor_loss(q, pi, max_u=2.0, action_l2=0.5).item(), 3.0 + 0.5 * np.mean(np.square(pi.numpy() / 2)))


def test_normalizer_matches_numpy_reference(rng):
    data = [rng.normal(3.0, 2.0, (50, 4)), rng.normal(3.0, 2.0, (70, 4))]
    data[0][:, 3] = 7.0  # a constant column: its std falls back to eps
    data[1][:, 3] = 7.0
    normalizer = Normalizer(4, eps=0.01, clip_range=5.0)
    for chunk in data:
        normalizer.update(chunk)
    everything = np.concatenate(data)
    mean = everything.mean(axis=0)
    std = np.sqrt(np.maximum(0.01**2, (everything**2).mean(axis=0) - mean**2))
    np.testing.assert_allclose(normalizer.mean, mean, rtol=1e-12)
    np.testing.assert_allclose(normalizer.std, std, rtol=1e-9)
    assert normalizer.std[3] == 0.01
    probe = np.array([[3.0, 100.0, -100.0, 7.0]])
    np.testing.assert_allclose(normalizer.normalize(probe), np.clip((probe - mean) / std, -5, 5))
    restored = Normalizer(4, eps=0.01, clip_range=5.0)
    restored.load_state_dict(normalizer.state_dict())
    np.testing.assert_array_equal(restored.std, normalizer.std)


def random_batch(rng, n: int) -> Transitions:
    return Transitions(
        obs=rng.standard_normal((n, 6)).astype(np.float32),
        next_obs=rng.standard_normal((n, 6)).astype(np.float32),
        goal=rng.standard_normal((n, 3)).astype(np.float32),
        action=rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        reward=-rng.integers(0, 2, n).astype(np.float32),
        relabelled=np.zeros(n, bool),
        original_reward=np.zeros(n, np.float32),
        episode=np.zeros(n, int),
        t=np.arange(n),
    )


def test_stacked_workers_give_the_sum_of_per_worker_gradients(rng):
    """Baselines' MpiAdam sums the workers' gradients; one stacked pass must equal that sum."""
    config = TrainConfig(hidden_units=16, hidden_layers=2)
    agent = DDPG(config, 6, 3, 2, torch.Generator().manual_seed(1))
    batches = [random_batch(rng, 8), random_batch(rng, 8)]

    def gradients(worker_batches):
        captured = {}
        original_steps = agent.critic_optimizer.step, agent.actor_optimizer.step
        agent.critic_optimizer.step = lambda: captured.setdefault("critic", [p.grad.clone() for p in agent.critic.parameters()])
        agent.actor_optimizer.step = lambda: captured.setdefault("actor", [p.grad.clone() for p in agent.actor.parameters()])
        agent.update(worker_batches)
        agent.critic_optimizer.step, agent.actor_optimizer.step = original_steps
        return captured

    stacked = gradients(batches)
    separate = [gradients([batch]) for batch in batches]
    for name in ("critic", "actor"):
        for together, first, second in zip(stacked[name], separate[0][name], separate[1][name]):
            torch.testing.assert_close(together, first + second, rtol=1e-5, atol=1e-6)


def test_polyak_update(rng):
    agent = DDPG(TrainConfig(hidden_units=8, hidden_layers=1, polyak=0.95), 6, 3, 2, torch.Generator().manual_seed(2))
    before = [p.clone() for p in agent.target_actor.parameters()]
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.add_(1.0)
    agent.update_targets()
    for old, main, new in zip(before, agent.actor.parameters(), agent.target_actor.parameters()):
        torch.testing.assert_close(new, 0.95 * old + 0.05 * main)


def test_exploration_noise_stays_within_bounds_and_randomises_a_share(rng):
    agent = DDPG(TrainConfig(hidden_units=8, hidden_layers=1), 6, 3, 4, torch.Generator().manual_seed(3))
    actions = np.zeros((20_000, 4), np.float32)
    explored = agent.explore(actions, rng)
    assert explored.min() >= -1 and explored.max() <= 1
    # Noise of std 0.2 almost never leaves |u| < 0.8 (4 sigma); a uniform action does so with
    # probability 1 - 0.8^4, so the share of such actions measures random_eps = 0.3.
    far = (np.abs(explored) > 0.8).any(axis=1).mean()
    expected = 0.3 * (1 - 0.8**4)
    assert abs(far - expected) < 5 * np.sqrt(expected * (1 - expected) / len(actions)) + 0.001


def test_normalizer_sums_float32_observations_in_float64(rng):
    """Observations arrive in float32; the sums are kept in float64 (a documented departure:
    baselines sums in float32). A float32 sum of 20,000 values is off by about 1e-4 of the
    mean; the float64 path matches the exact mean to 1e-12."""
    chunks = [rng.normal(3.0, 2.0, (10_000, 2)).astype(np.float32) for _ in range(2)]
    normalizer = Normalizer(2, eps=0.01, clip_range=5.0)
    for chunk in chunks:
        normalizer.update(chunk)
    exact = np.concatenate(chunks).astype(np.float64)
    np.testing.assert_allclose(normalizer.mean, exact.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(normalizer.std, exact.std(axis=0), rtol=1e-9)


def test_exploration_is_noise_then_clip_then_whole_action_replacement_draw_for_draw():
    """baselines' get_actions: u + noise_eps * max_u * N(0, 1), clipped to [-max_u, max_u],
    then the whole action replaced by a uniform one with probability random_eps. Recomputed
    here with the same generator, at max_u = 2 and with actions on the bounds, so the scale,
    the clip and the order all show."""
    config = TrainConfig(hidden_units=8, hidden_layers=1, max_u=2.0, noise_eps=0.3, random_eps=0.25)
    agent = DDPG(config, 6, 3, 4, torch.Generator().manual_seed(3))
    actions = np.random.default_rng(1).uniform(-2.0, 2.0, (400, 4))
    actions[:100] = 2.0
    actions[100:200] = -2.0
    explored = agent.explore(actions, np.random.default_rng(5))
    draws = np.random.default_rng(5)
    noisy = np.clip(actions + 0.3 * 2.0 * draws.standard_normal(actions.shape), -2.0, 2.0)
    uniform = draws.uniform(-2.0, 2.0, actions.shape)
    replaced = draws.binomial(1, 0.25, (len(actions), 1)).astype(bool)
    assert explored.dtype == np.float32
    np.testing.assert_array_equal(explored, np.where(replaced, uniform, noisy).astype(np.float32))
    assert (explored[:100][~replaced[:100, 0]] == 2.0).any()  # the upper bound was reached and held


def test_the_rollout_copy_of_the_actor_takes_the_trained_weights():
    """On a GPU the rollouts act with a CPU copy of the actor, synced after every cycle's updates."""
    import copy

    agent = DDPG(TrainConfig(hidden_units=8, hidden_layers=1), 6, 3, 2, torch.Generator().manual_seed(4))
    agent.rollout_actor = copy.deepcopy(agent.actor)  # what a CUDA agent holds
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.add_(0.5)
    agent.sync_rollout_actor()
    for trained, copied in zip(agent.actor.parameters(), agent.rollout_actor.parameters()):
        torch.testing.assert_close(copied, trained)
    assert agent.rollout_actor is not agent.actor


def test_raw_inputs_are_clipped_on_both_sides_before_normalising():
    # norm_clip far out, so that only the raw clip can make two inputs alike.
    config = TrainConfig(hidden_units=8, hidden_layers=1, clip_obs=2.0, norm_clip=1e9)
    agent = DDPG(config, 6, 3, 2, torch.Generator().manual_seed(5))
    for sign in (-1.0, 1.0):
        far, edge = np.full((1, 6), sign * 1e6), np.full((1, 6), sign * 2.0)
        np.testing.assert_array_equal(agent.normalized_obs(far), agent.normalized_obs(edge))
        np.testing.assert_array_equal(agent.normalized_goal(far[:, :3]), agent.normalized_goal(edge[:, :3]))
        assert not np.array_equal(agent.normalized_obs(edge), agent.normalized_obs(edge * 0.5))


def updated_weights(config: TrainConfig, batches: list[Transitions]) -> torch.Tensor:
    agent = DDPG(config, 6, 3, 2, torch.Generator().manual_seed(11))
    agent.update(batches)
    return torch.cat([p.detach().flatten() for p in [*agent.actor.parameters(), *agent.critic.parameters()]])


def test_reward_scale_multiplies_every_reward_of_the_update(rng):
    """A scale of 3 updates as rewards three times as large do at scale 1, relabelled
    transitions' rewards included (the batch has both kinds); a scale of 1 changes nothing."""
    batches = [random_batch(rng, 8), random_batch(rng, 8)]
    for batch in batches:
        batch.relabelled[: len(batch.relabelled) // 2] = True
    tripled = [dataclasses.replace(batch, reward=3 * batch.reward) for batch in batches]
    plain = TrainConfig(hidden_units=8, hidden_layers=1)
    scaled = updated_weights(TrainConfig(hidden_units=8, hidden_layers=1, reward_scale=3.0), batches)
    assert torch.equal(scaled, updated_weights(plain, tripled))
    assert not torch.equal(scaled, updated_weights(plain, batches))
    assert torch.equal(updated_weights(TrainConfig(hidden_units=8, hidden_layers=1, reward_scale=1), batches),
                       updated_weights(plain, batches))


def test_the_update_batch_is_float32_as_in_baselines(rng):
    agent = DDPG(TrainConfig(hidden_units=8, hidden_layers=1), 6, 3, 2, torch.Generator().manual_seed(6))
    batch = random_batch(rng, 4)
    batch = dataclasses.replace(batch, reward=batch.reward.astype(np.float64))  # what a caller may hand in
    tensors = agent._batch([batch])
    assert {name: tensor.dtype for name, tensor in tensors.items()} == dict.fromkeys(tensors, torch.float32)


def test_a_bf16_update_runs_its_products_in_bfloat16_and_stays_near_fp32(rng):
    batches = [random_batch(rng, 16), random_batch(rng, 16)]
    after = {}
    for precision in ("fp32", "bf16"):
        agent = DDPG(TrainConfig(hidden_units=16, hidden_layers=2, precision=precision), 6, 3, 2,
                     torch.Generator().manual_seed(7))
        agent.update(batches)
        after[precision] = torch.cat([p.detach().flatten() for p in [*agent.actor.parameters(), *agent.critic.parameters()]])
    assert not torch.equal(after["fp32"], after["bf16"])
    torch.testing.assert_close(after["bf16"], after["fp32"], rtol=0, atol=5e-3)


def test_the_monitoring_losses_are_per_transition_means_however_the_workers_split(rng):
    """(critic loss, actor loss, mean Q): two workers' batches give what their stack gives as one."""
    batches = [random_batch(rng, 8), random_batch(rng, 8)]
    stacked = Transitions(**{name: np.concatenate([getattr(b, name) for b in batches])
                             for name in Transitions.__dataclass_fields__})
    returned = []
    for worker_batches in (batches, [stacked]):
        agent = DDPG(TrainConfig(hidden_units=16, hidden_layers=1), 6, 3, 2, torch.Generator().manual_seed(8))
        returned.append(agent.update(worker_batches))
    torch.testing.assert_close(returned[0], returned[1])


def test_layers_start_glorot_uniform_with_zero_biases_as_in_baselines():
    """baselines/her/util.py `nn`: tf.layers.dense with xavier_initializer, U(-b, b) with
    b = sqrt(6 / (fan_in + fan_out)), and zero biases."""
    agent = DDPG(TrainConfig(hidden_units=256, hidden_layers=3), 10, 3, 4, torch.Generator().manual_seed(9))
    layers = [layer for network in (agent.actor, agent.critic) for layer in network.modules()
              if isinstance(layer, torch.nn.Linear)]
    assert len(layers) == 8
    for layer in layers:
        bound = (6.0 / (layer.in_features + layer.out_features)) ** 0.5
        weight = layer.weight.detach()
        assert weight.abs().max() <= bound
        # At least 256 draws per layer: both ends of the interval are reached.
        assert weight.max() > 0.9 * bound and weight.min() < -0.9 * bound
        assert torch.count_nonzero(layer.bias) == 0


def test_the_critic_gives_one_value_per_observation_goal_and_action(rng):
    agent = DDPG(TrainConfig(hidden_units=8, hidden_layers=1), 6, 3, 2, torch.Generator().manual_seed(10))
    batch = agent._batch([random_batch(rng, 5)])
    assert agent.critic(batch["inputs"], batch["action"]).shape == (5, 1)
    assert agent.target_critic(batch["inputs"], batch["action"]).shape == (5, 1)
