"""Rollouts of any policy in a MotorEnv from given start poses and goals: the loop every protocol, check and test runs."""
from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp


def start_state(env, pose, goal) -> TensorDict:
    n, dev = env.num_envs, env.device
    pose = torch.as_tensor(pose, dtype=torch.float32, device=dev).reshape(-1, 3).expand(n, 3).clone()
    goal = torch.as_tensor(goal, dtype=torch.float32, device=dev).reshape(-1, 2).expand(n, 2).clone()
    return env.reset(TensorDict(pose=pose, desired_goal=goal, batch_size=[n], device=dev), set_state=True)


@torch.no_grad()
def rollout(env, policy, td, steps: int, record_every: int | None = 1, stop_on_arrival=False,
            on_step=None, desc: str | None = None, progress=True):
    """Run `steps` control steps from reset tensordict `td`. Returns dict(poses (T', N, 3) on CPU
    recorded every `record_every` steps (incl. the start; None: not recorded), times (T',),
    first_arrival (N,) = first time |r - r_T| < threshold (NaN if never), final td)."""
    from tqdm.auto import tqdm

    n, t_c = env.num_envs, env.params.t_c
    thr = env.task.threshold
    goal = td.get("desired_goal")
    first = torch.full((n,), float("nan"), device=env.device)
    poses, times = [], []
    if record_every:
        poses.append(td.get("pose").cpu())
        times.append(0.0)
    bar = tqdm(range(steps), desc=desc, leave=False, disable=not progress, mininterval=1.0)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for k in bar:
            td = step_mdp(env.step(policy(td)), keep_other=False)
            pose = td.get("pose")
            d = (pose[:, :2] - goal).norm(dim=-1)
            first = torch.where(torch.isnan(first) & (d < thr), (k + 1) * t_c, first)
            if on_step is not None:
                on_step(k, td, d)
            if record_every and (k + 1) % record_every == 0:
                poses.append(pose.cpu())
                times.append((k + 1) * t_c)
            if stop_on_arrival and not bool(torch.isnan(first).any()):
                break
    bar.close()
    out = dict(first_arrival=first.cpu(), td=td)
    if record_every:
        out["poses"] = torch.stack(poses, 0)
        out["times"] = torch.tensor(times)
    return out


def steps_for(duration: float, t_c: float = 0.1) -> int:
    return max(1, int(round(float(duration) / t_c)))
