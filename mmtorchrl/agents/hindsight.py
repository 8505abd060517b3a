"""Hindsight experience replay for batched collection, relabelled at insertion time.

The collector returns [N, T] batches (envs on dim 0, time on dim 1, `split_trajs=False`). An
episode may span several batches, so `HindsightRelabeller` keeps each env's unfinished episode
(right-aligned in a small carry window) and only emits transitions of finished episodes: every
relabelled goal is then an achieved position of the same env and the same episode, at the same
or a later step ("future") or at its last step ("final"), never bounded by the batch length.

Relabelled transitions get their reward, terminated, done and local-frame "target" (root and
next) recomputed from the stored global poses by the env's own pure `goal_outcome`, so they
are exactly what the env would have produced had that goal been the target.
"""
from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase

from mmtorchrl.errors import ConfigError, shown

STRATEGIES = ("future", "final")

# Keys the relabelling reads besides what the networks need.
RELABEL_KEYS = ["pose", "desired_goal", "time", ("next", "pose"), ("next", "achieved_goal"),
                ("next", "desired_goal"), ("next", "time"), ("next", "reward"), ("next", "done"),
                ("next", "terminated"), ("next", "truncated")]


class HindsightRelabeller:
    """Turns collector batches [N, T] into flat transitions of finished episodes, plus
    relabelled copies: about her_ratio of the emitted transitions are relabelled
    (her_ratio / (1 - her_ratio) copies per real transition).

    goal_outcome(pose, goal, time) -> (reward, terminated, target) is the env's pure function.
    max_carry bounds how long an unfinished episode is held back (envs that never truncate):
    longer ones are emitted as if they had ended at the batch's last step.
    Output keys: the input keys plus "relabelled" (bool, batch-shaped) and, when
    `with_source=True`, "her_source" (int64 (3,): env, step in window, goal step in window) for tests.
    """

    def __init__(self, goal_outcome: Callable, strategy: str = "future", her_ratio: float = 0.8,
                 max_carry: int = 1000, generator: torch.Generator | None = None, with_source: bool = False):
        if strategy not in STRATEGIES:
            raise ConfigError(f"replay.her_strategy: unknown strategy {shown(strategy)}; allowed: {', '.join(STRATEGIES)}")
        if not 0.0 <= her_ratio < 1.0:
            raise ConfigError(f"replay.her_ratio: fraction of relabelled samples must be in [0, 1), got {shown(her_ratio)}")
        self.goal_outcome = goal_outcome
        self.strategy = strategy
        self.her_ratio = float(her_ratio)
        self.max_carry = int(max_carry)
        self.generator = generator
        self.with_source = with_source
        self.carry: TensorDictBase | None = None  # [N, Lc] unfinished episodes, right-aligned
        self.carry_valid: torch.Tensor | None = None  # [N, Lc] bool

    def reset(self):
        """Drop unfinished episodes (e.g. after a resume, when the envs restart)."""
        self.carry = None
        self.carry_valid = None

    @property
    def copies_per_transition(self) -> float:
        return self.her_ratio / (1.0 - self.her_ratio)

    def _finished(self, batch: TensorDictBase):
        """(window [N, L]: the carried steps then `batch`, complete [N, L]: steps of finished episodes,
        start, end [N, L]: the first and last step of each step's episode); keeps the unfinished episodes
        for the next call."""
        if batch.ndim != 2:
            raise ValueError(f"HindsightRelabeller expects an [N, T] collector batch, got shape {tuple(batch.shape)}")
        dev = batch.device
        n, T = batch.shape
        valid_new = torch.ones(n, T, dtype=torch.bool, device=dev)
        if self.carry is not None:
            window = torch.cat([self.carry, batch], dim=1)
            valid = torch.cat([self.carry_valid, valid_new], dim=1)
        else:
            window, valid = batch, valid_new
        L = window.shape[1]
        ar = torch.arange(L, device=dev).expand(n, L)
        done = window.get(("next", "done")).reshape(n, L) & valid
        n_before = done.cumsum(1) - done.long()  # episode index of each step within the window
        n_done = done.sum(1, keepdim=True)
        trailing = valid & (n_before == n_done)  # steps of each env's unfinished episode
        trail_len = trailing.sum(1)
        flush = trail_len >= self.max_carry  # too long to hold back: emit as if ended now
        done_f = done.clone()
        done_f[flush, L - 1] = True
        complete = valid & ~(trailing & ~flush[:, None])
        pos = torch.where(done_f, ar, torch.full_like(ar, L))
        end = torch.flip(torch.cummin(torch.flip(pos, [1]), 1).values, [1])  # last step of each step's episode

        # carry the unfinished episodes to the next call
        keep = trailing & ~flush[:, None]
        c = keep.sum(1)
        lc = int(c.max()) if n else 0
        if lc > 0:
            self.carry = window[:, L - lc:].clone()
            self.carry_valid = torch.arange(lc, device=dev).expand(n, lc) >= (lc - c)[:, None]
        else:
            self.reset()

        prev_end = torch.cat([torch.ones_like(done_f[:, :1]), done_f[:, :-1] | ~valid[:, :-1]], 1)
        # the first step of each step's episode
        start = torch.cummax(torch.where(valid & prev_end, ar, torch.zeros_like(ar)), 1).values
        return window, complete, start, end

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        window, complete, _, end = self._finished(batch)
        dev = window.device
        env_i, step_t = torch.nonzero(complete, as_tuple=True)
        real = window[env_i, step_t]
        real.set("relabelled", torch.zeros(real.shape[0], 1, dtype=torch.bool, device=dev))
        if self.with_source:
            real.set("her_source", torch.stack([env_i, step_t, step_t], -1))
        if self.her_ratio == 0.0 or env_i.numel() == 0:
            return real
        src = self._copies(env_i)
        ei, st = env_i[src], step_t[src]
        gt = self._goal_steps(st, end[ei, st])
        goal = window.get(("next", "achieved_goal"))[ei, gt]
        her = self.relabel(window[ei, st], goal)
        if self.with_source:
            her.set("her_source", torch.stack([ei, st, gt], -1))
        return torch.cat([real, her], 0)

    def _copies(self, items: torch.Tensor) -> torch.Tensor:
        """Indices into `items` of the relabelled copies: copies_per_transition of each on average (its
        whole part for every item, the fraction drawn per item)."""
        k = self.copies_per_transition
        k_int = int(k)
        reps = [torch.ones_like(items, dtype=torch.bool)] * k_int
        if k - k_int > 1e-9:
            reps.append(torch.rand(items.shape, device=items.device, generator=self.generator) < (k - k_int))
        return torch.cat([torch.nonzero(r).squeeze(-1) for r in reps]) if reps else items[:0]

    def _goal_steps(self, first: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        """The step whose achieved position becomes the goal: uniform in [first, last] ("future"), or last."""
        if self.strategy == "final":
            return last
        u = torch.rand(first.shape, device=first.device, generator=self.generator)
        return torch.minimum(first + (u * (last - first + 1).to(u.dtype)).long(), last)

    def relabel(self, td: TensorDictBase, goal: torch.Tensor) -> TensorDictBase:
        """Copy of transitions `td` (flat) with desired goal `goal`, everything goal-derived recomputed."""
        td = td.clone()
        _, _, target = self.goal_outcome(td.get("pose"), goal, td.get("time"))
        reward, terminated, next_target = self.goal_outcome(td.get(("next", "pose")), goal, td.get(("next", "time")))
        ended = td.get(("next", "done"))
        td.set("desired_goal", goal)
        td.set("target", target)
        td.set(("next", "desired_goal"), goal)
        td.set(("next", "target"), next_target)
        td.set(("next", "reward"), reward.to(td.get(("next", "reward")).dtype))
        td.set(("next", "terminated"), terminated)
        td.set(("next", "truncated"), ended & ~terminated)
        td.set(("next", "done"), terminated | ended)
        td.set("relabelled", torch.ones(td.shape[0], 1, dtype=torch.bool, device=td.device))
        return td


class SequenceRelabeller(HindsightRelabeller):
    """Hindsight replay for recurrent networks (agent.memory=gru): finished episodes cut into windows
    of `burn_in + seq_len` consecutive steps, each a replay item [W] of its own.

    Window j of an episode starting at step s learns on steps s + j * seq_len ... + seq_len - 1 and
    starts `burn_in` steps earlier (at the episode's first step for j = 0, whose state is exactly zero
    there), so the GRU starts from a zero state and warms up before the steps it learns on. Records
    after the episode's end are padding. Each window carries "is_init" (root and next: True at its
    first record; the networks run it as one sequence from a zero state) and "loss_mask" (learning
    steps of the episode, not after the first arrival at a relabelled goal).

    Relabelled copies (her_ratio / (1 - her_ratio) per window, as for transitions) take one goal for the
    whole window, an achieved position of the same episode at or after its first learning step
    ("future") or at its end ("final"), everything goal-derived recomputed by `goal_outcome`."""

    def __init__(self, goal_outcome: Callable, seq_len: int = 16, burn_in: int = 16, **kwargs):
        super().__init__(goal_outcome, **kwargs)
        if int(seq_len) < 1 or int(burn_in) < 0:
            raise ConfigError(f"replay.seq_len / replay.burn_in: need seq_len >= 1 and burn_in >= 0, got "
                              f"{shown(seq_len)} / {shown(burn_in)}")
        self.seq_len, self.burn_in = int(seq_len), int(burn_in)
        self.length = self.seq_len + self.burn_in

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        window, complete, start, end = self._finished(batch)
        dev = window.device
        n, L = window.shape
        ar = torch.arange(L, device=dev).expand(n, L)
        anchor = complete & ((ar - start) % self.seq_len == 0)  # each window's first learning step
        env_i, a = torch.nonzero(anchor, as_tuple=True)
        first = torch.maximum(a - self.burn_in, start[env_i, a])
        steps = first[:, None] + torch.arange(self.length, device=dev)  # [M, W]
        last = end[env_i, a][:, None]
        valid = steps <= last
        learn = valid & (steps >= a[:, None]) & (steps < a[:, None] + self.seq_len)
        rows = env_i[:, None].expand_as(steps)
        real = window[rows, steps.clamp(max=L - 1)]
        real = self._finish(real, valid, learn, relabelled=False)
        if self.her_ratio == 0.0 or env_i.numel() == 0:
            return real
        src = self._copies(env_i)
        g = self._goal_steps(a[src], last[src, 0])
        goal = window.get(("next", "achieved_goal"))[env_i[src], g]
        her = self.relabel(window[rows[src], steps[src].clamp(max=L - 1)], goal[:, None].expand(-1, self.length, -1))
        return torch.cat([real, self._finish(her, valid[src], learn[src], relabelled=True)], 0)

    def relabel(self, td: TensorDictBase, goal: torch.Tensor) -> TensorDictBase:
        td = super().relabel(td.reshape(-1), goal.reshape(-1, goal.shape[-1]))
        return td.reshape(goal.shape[:-1])

    @staticmethod
    def _finish(td: TensorDictBase, valid: torch.Tensor, learn: torch.Tensor, relabelled: bool) -> TensorDictBase:
        """Set a window's masks: steps after its first termination from the first learning step on are not
        learned on (a relabelled goal may be reached before the episode's end; one reached in the burn-in
        only shaped the state), "is_init" marks the first record."""
        term = td.get(("next", "terminated")).squeeze(-1) & valid & learn.cummax(-1).values
        before = (term.cumsum(-1) - term.long()) == 0
        init = torch.zeros_like(valid)
        init[:, 0] = True
        td.set("loss_mask", learn & before)
        td.set("is_init", init[..., None])
        td.set(("next", "is_init"), init[..., None].clone())
        td.set("relabelled", torch.full_like(init[..., None], relabelled))
        return td
