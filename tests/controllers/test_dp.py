"""The dynamic-programming controller (mmtorchrl.controllers.dp): grid reads, exact noise-free answers,
agreement of the table's prediction with rollouts in the env, and its errors."""
import math

import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.controllers.baselines import BaselinePolicy, make_baseline
from mmtorchrl.controllers.dp import DPPolicy, DPSettings, GridValue, action_grid
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state
from mmtorchrl.physics import make_motor_params

SMALL = DPSettings(half_width=12.0, spacing=0.5, samples=16)


def _run(env, pol, goal, steps):
    """First arrival (N,) from (0,0,0) towards `goal` over `steps` control steps."""
    td = start_state(env, torch.zeros(3), torch.tensor(goal))
    return rollout(env, pol, td, steps, record_every=None, progress=False)["first_arrival"]


def test_grid_reads_nodes_exactly_and_interpolates_bilinearly():
    g = GridValue(2.0, 0.5)
    table = g.nodes[:, 0] * 3.0 - g.nodes[:, 1] * 2.0 + 1.0  # linear: bilinear reads it exactly
    p = torch.tensor([[0.0, 0.0], [1.5, -2.0], [0.3, 0.77], [-1.9, 1.1]])
    assert torch.allclose(g.read(table, p), p[:, 0] * 3 - p[:, 1] * 2 + 1, atol=1e-5)
    assert g.inside(torch.tensor([[2.0, -2.0], [2.01, 0.0]])).tolist() == [True, False]


def test_action_grids():
    s = DPSettings(w_levels=5, v_levels=3)
    assert action_grid("rotor", s).shape == (5, 1) and action_grid("translator", s).shape == (3, 1)
    fc = action_grid("full_control", s)
    assert fc.shape == (15, 2) and fc[:, 0].min() == -1 and fc[:, 1].max() == 1 and fc[:, 1].min() == 0


def test_noise_free_full_control_navigation_is_straight_and_exact():
    """Target 10a ahead without noise: 5 steps at v_max (2a each) is the optimum; the DP predicts
    exactly 0.5 tau and drives straight at full speed."""
    env = MotorEnv(motor="full_control", task="navigation", num_envs=2, brownian=False, max_steps=None)
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), DPSettings(half_width=12.0, spacing=0.5, samples=1))
    assert pol.table.predicted_value(torch.tensor([[10.0, 0.0]])).item() == pytest.approx(-0.5, abs=1e-5)
    first = _run(env, pol, [10.0, 0.0], 10)
    assert torch.allclose(first, torch.full((2,), 0.5))


def test_noise_free_timed_full_control_arrives_in_the_window():
    env = MotorEnv(motor="full_control", task="timed_arrival", T_c=1.0, num_envs=2, brownian=False,
                   max_steps=None)
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), DPSettings(half_width=8.0, spacing=0.5, samples=1))
    assert pol.table.T == 20  # (T_c + 1 tau) / t_c
    assert pol.table.predicted_value(torch.tensor([[4.0, 0.0]])).item() == pytest.approx(1.0, abs=1e-5)
    first = _run(env, pol, [4.0, 0.0], 30)
    assert ((first >= 1.0 - 1e-6) & (first <= 2.0 + 1e-6)).all(), first


@pytest.mark.slow
def test_prediction_matches_rollouts_with_noise():
    """What the table expects at the start is what its controller then does in the env, with fresh
    noise: the model (one env step per action and noise draw, read back on the grid) is the env's."""
    env = MotorEnv(motor="rotor", R=1.0, task="navigation", num_envs=400, max_steps=None, seed=3)
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), DPSettings(half_width=14.0, spacing=0.4, samples=32))
    pred = -pol.table.predicted_value(torch.tensor([[10.0, 0.0]])).item()
    first = _run(env, pol, [10.0, 0.0], 40)
    assert not first.isnan().any()
    assert first.mean().item() == pytest.approx(pred, rel=0.08)
    assert 0.5 <= first.mean().item() < 1.0  # at least the noise-free 0.5 tau, and no detours


def test_timed_rotor_dp_waits_and_lands_in_the_window_more_than_going_straight():
    env = MotorEnv(motor="rotor", R=1.0, task="timed_arrival", T_c=2.0, num_envs=300, max_steps=None, seed=1)
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), SMALL)
    first = _run(env, pol, [6.0, 0.0], 50)
    ok = ~first.isnan()
    early = (first[ok] < 2.0 - 1e-6).float().sum() / 300
    window = ((first[ok] >= 2.0 - 1e-6) & (first[ok] <= 3.0 + 1e-6)).float().sum() / 300
    straight = _run(env, BaselinePolicy(env, "steer"), [6.0, 0.0], 50)
    assert early < 0.05 and window > 0.6, (early, window)
    assert (straight < 2.0).float().mean() > 0.9  # going straight would arrive early


def test_dp_needs_free_space_and_its_kind():
    pol = make_baseline(MotorEnv(motor="rotor", R=5.0, num_envs=1), "dp", dp_settings=SMALL)
    assert isinstance(pol, DPPolicy) and pol.meta["baseline"] == "dp" and pol.table.s == SMALL
    env = MotorEnv(motor="rotor", R=1.0, world="square_channel", num_envs=1)
    with pytest.raises(ConfigError, match="do not apply in a channel"):
        make_baseline(env, "dp", dp_settings=SMALL)  # in a channel, baseline:dp is the channel DP's
    with pytest.raises(ConfigError, match="free_space"):
        DPPolicy(env, BaselinePolicy(env, "steer"))
    with pytest.raises(ConfigError, match="make_baseline"):
        BaselinePolicy(MotorEnv(num_envs=1), "dp")


def test_stay_objective_keeps_the_motor_at_the_target_as_predicted():
    """objective 'stay' (sigma): from the target, the summed distance over the horizon the table
    predicts is what the controller does in the env, and it stays near the target (well inside the
    1a arrival circle's scale, and far tighter than drifting)."""
    env = MotorEnv(motor="full_control", task="localization", num_envs=500, max_steps=None, seed=2)
    s = DPSettings(half_width=4.0, spacing=0.25, samples=48, horizon=1.0, objective="stay")
    pol = DPPolicy(env, BaselinePolicy(env, "steer"), s)
    pred = -pol.table.predicted_value(torch.zeros(1, 2)).item()  # sum of t_c * distance over 10 steps
    dist = []
    rollout(env, pol, start_state(env, torch.zeros(3), torch.zeros(2)), 10, record_every=None,
            on_step=lambda k, td, d: dist.append(d.mean().item()), progress=False)
    total = 0.1 * sum(dist)
    assert total == pytest.approx(pred, rel=0.1)
    assert total / 1.0 < 1.0  # mean distance over the horizon, in a
    with pytest.raises(ConfigError, match="objective"):
        DPPolicy(env, BaselinePolicy(env, "steer"), DPSettings(objective="hover"))


def test_transport_dp_sweep_equals_the_per_draw_average():
    """TransportDP's sweeps use the draws as one transition matrix; its Q equals relative value
    iteration written over the draws themselves (the form before the matrix), to rounding."""
    import dataclasses

    from mmtorchrl.controllers.dp import TransportDP, one_step
    from mmtorchrl.physics.motors import make_motor_params

    params, s, phis = make_motor_params("rotor", R=1.0), DPSettings(samples=64, w_levels=11), 72
    dp = TransportDP(params, "rotor", s, phis=phis)
    step = one_step(dataclasses.replace(params, translational_noise=False), "rotor", action_grid("rotor", s),
                    s.samples, s.seed, torch.float64)[None]
    ph = torch.linspace(-math.pi, math.pi, phis + 1)[:-1].to(torch.float64)[:, None, None]
    gain = torch.cos(ph) * step[..., 0] - torch.sin(ph) * step[..., 1]
    u = (ph + step[..., 2] + math.pi) / (2 * math.pi) * phis
    i0, fr = u.floor().long() % phis, u - u.floor()
    h = torch.zeros(phis, dtype=torch.float64)
    for _ in range(2000):
        q = (gain + (1 - fr) * h[i0] + fr * h[(i0 + 1) % phis]).mean(-1)
        hn = q.amax(-1) - q.amax(-1)[phis // 2]
        done, h = torch.allclose(hn, h, atol=1e-10), hn
        if done:
            break
    torch.testing.assert_close(dp.q, q, rtol=0, atol=1e-12)
    assert torch.equal(dp.q.argmax(-1), q.argmax(-1))


def test_far_transport_hands_off_grid_targets_to_the_transport_controller():
    """DPSettings.far = "transport": on the grid the table acts as with the steer fallback; off it
    TransportDPPolicy, the transport DP's greedy action for the heading error towards the target
    (the translator: full speed facing it, none facing away). Unknown values and timed tables are
    one-line errors."""
    import dataclasses

    from mmtorchrl.controllers.dp import TransportDPPolicy

    env = MotorEnv(motor="translator", task="navigation", num_envs=4, max_steps=None, seed=0)
    far = DPPolicy(env, BaselinePolicy(env, "steer"), dataclasses.replace(SMALL, far="transport"))
    near = DPPolicy(env, BaselinePolicy(env, "steer"), SMALL)
    assert isinstance(far.fallback, TransportDPPolicy) and far.meta == near.meta
    td = env.reset()
    td["pose"] = torch.zeros(4, 3)  # at the origin facing +x; targets 5a ahead (on the grid), 100a ahead,
    td["desired_goal"] = torch.tensor([[5.0, 0.0], [100.0, 0.0], [-100.0, 0.0], [0.0, 100.0]])  # behind, left
    a = far(td.clone())["action"]
    assert torch.equal(a[0], near(td.clone())["action"][0])
    assert torch.equal(a[1:], far.fallback.dp.action(torch.tensor([0.0, math.pi, -math.pi / 2])))
    assert a[1].item() == 1.0 and a[2].item() == 0.0
    with pytest.raises(ConfigError, match="dp.far: unknown 'wall'; allowed: steer, transport"):
        DPPolicy(env, BaselinePolicy(env, "steer"), dataclasses.replace(SMALL, far="wall"))
    timed = MotorEnv(motor="translator", task="timed_arrival", num_envs=1)
    with pytest.raises(ConfigError, match="dp.far: 'transport' ignores the time"):
        DPPolicy(timed, BaselinePolicy(timed, "steer"), dataclasses.replace(SMALL, far="transport"))


@pytest.mark.parametrize("field, value, message", [
    ("spacing", 0, "dp.spacing: must be a number > 0"), ("samples", 0, "dp.samples: must be an integer >= 1"),
    ("w_levels", 1, "dp.w_levels: must be an integer >= 2"), ("horizon", "abc", "dp.horizon: must be a number > 0"),
    ("objective", "fly", "dp.objective: unknown 'fly'; allowed: auto, arrive, stay"),
    ("spacing", 40.0, "dp.spacing: must be at most dp.half_width"),
])
def test_dp_settings_out_of_range_are_one_line_errors(field, value, message):
    """Bad DP settings (evaluate's dp.*, imitation.dp.*, the dp command's flags) are one line naming the
    field, not a ZeroDivisionError or a TypeError deep in the solve."""
    with pytest.raises(ConfigError) as info:
        DPSettings.resolve("navigation", make_motor_params("full_control"), **{field: value})
    assert str(info.value).startswith(message) and "\n" not in str(info.value), str(info.value)


def test_integer_settings_given_as_whole_floats_become_ints():
    """3e5-style values pass the integer rules, so the settings store them as ints (range() and
    torch.linspace refuse floats)."""
    from mmtorchrl.controllers.params import BaselineParams

    b, d = BaselineParams(lookahead=5.0), DPSettings(w_levels=9.0, samples=4.8e1)
    assert type(b.lookahead) is int and type(d.w_levels) is int and d.samples == 48 and type(d.samples) is int
