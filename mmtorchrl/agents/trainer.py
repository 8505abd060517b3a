"""The DDPG/TD3 + prioritized hindsight replay training loop (train.py calls `train(cfg)`), after
TorchRL's sota-implementations/ddpg/ddpg.py: every object comes from a `make_*` factory, then each
iteration collects a [num_envs, T] batch with OU noise -> counts its finished episodes (curriculum,
success, return) -> labels (imitation), relabels finished episodes and extends the prioritized buffer
-> takes a fixed number of gradient updates (each with a priority update and a soft target update)
-> logs, evaluates on the fixed set (best.pt) and checkpoints (last.pt).
"""
from __future__ import annotations

import contextlib
import math
import random
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from mmtorchrl.agents.checkpoint import (
    init_actor,
    load_checkpoint,
    load_replay_state,
    remove_stale_temporaries,
    replay_state,
    reused_run_dir,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from mmtorchrl.agents.factories import (
    add_memory_primer,
    make_actor_critic,
    make_collector,
    make_curriculum,
    make_exploration_policy,
    make_loss,
    make_net_config,
    make_optimizer,
    make_relabeller,
    make_replay_buffer,
    make_train_env,
    replay_keys,
)
from mmtorchrl.agents.finite import NonFiniteError, check_finite
from mmtorchrl.agents.imitation import make_imitation
from mmtorchrl.agents.loggers import Progress, RunLogger, run_figures
from mmtorchrl.agents.networks import policy_head
from mmtorchrl.agents.resume import check_resume
from mmtorchrl.agents.selection import make_selection, policy_map_figure
from mmtorchrl.agents.stopping import StopRequests
from mmtorchrl.config_rules import TRAIN_RULES, check_config
from mmtorchrl.envs.factory import make_env
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.obstacles import set_num_threads

__all__ = ["NonFiniteError", "Trainer", "mean_logs", "train"]

def seed_everything(seed: int):
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def episode_stats(batch) -> dict:
    """Finished episodes in a collector batch: count, successes (reward > 0 at the last step), return, length."""
    done = batch.get(("next", "done")).squeeze(-1)
    n = int(done.sum())
    if n == 0:
        return {"episodes": 0}
    r = batch.get(("next", "reward")).squeeze(-1)[done]
    ret = batch.get(("next", "episode_reward")).squeeze(-1)[done]
    length = batch.get(("next", "step_count")).squeeze(-1)[done].float()
    return {"episodes": n, "success": (r > 0).float().mean().item(), "return": ret.mean().item(),
            "length": length.mean().item()}


def mean_logs(logs: list) -> dict:
    """Mean of each key over the update records that have it (bc_loss only exists for updates
    whose batch held a demonstration; TD3's actor-free steps have no actor terms)."""
    keys = dict.fromkeys(k for d in logs for k in d)
    return {k: float(np.mean([d[k] for d in logs if k in d])) for k in keys}


class _Every:
    """Frame counts at which something is due: every `n` frames after `frames` (never with n = 0)."""

    def __init__(self, n, frames: int):
        self.n = int(n or 0)
        self.next = (frames // self.n + 1) * self.n if self.n else math.inf

    def due(self, frames: int) -> bool:
        if frames < self.next:
            return False
        self.next += self.n
        return True


class Trainer:
    """Owns every training object; `run()` trains to cfg.collector.total_frames."""

    def __init__(self, cfg, run_dir=None, overrides=None):
        check_config(cfg, TRAIN_RULES)  # bad numbers fail here, in one line, before any work
        self.cfg, t = cfg, cfg.train
        if t.threads:
            set_num_threads(int(t.threads))
        seed_everything(int(cfg.env.seed))
        self.run_dir = Path(run_dir or ".").resolve()
        # the launch's command-line overrides, saved in every checkpoint: `resume=<run dir>` alone relaunches with them
        self.overrides = [str(o) for o in overrides] if overrides is not None else None
        self.env = make_env(cfg)
        self.device = self.env.device
        self.train_env = make_train_env(self.env)
        self.net = make_net_config(cfg, self.env)
        self.actor, self.critic = make_actor_critic(self.net, self.device)
        if cfg.agent.get("init_policy"):  # before the loss copies the actor into its target
            init_actor(self.actor, self.net, cfg.agent.init_policy)
        add_memory_primer(self.train_env, self.actor)  # a recurrent actor's state, zeroed at each reset
        self.explore, self.ou = make_exploration_policy(cfg, self.actor, self.train_env.action_spec, self.device)
        self.loss, self.target_updater = make_loss(cfg, self.actor, self.critic, self.train_env.action_spec)
        self.opt_actor, self.opt_critic = make_optimizer(cfg, self.loss)
        memory = self.net.recurrent
        self.replay = make_replay_buffer(cfg, self.device, memory=memory)
        self.imitation = make_imitation(cfg, self.env, self.actor, self.device, memory)  # conf/imitation/; None: off
        self.keys = replay_keys(self.net, self.imitation.keys if self.imitation else ())
        self.her = make_relabeller(cfg, self.env, memory=memory)
        self.curriculum = make_curriculum(cfg, self.env)
        self.frames, self.updates, self.history = 0, 0, []  # history: per-iteration scalars (also what tests read)
        self.resumed_from, self.interrupted, self.stop_signal = None, False, None  # request_stop sets the last two
        self.selection = make_selection(cfg, self.env, self.actor, self.curriculum.final_distance)  # best.pt
        if cfg.get("resume"):
            self.load(cfg.resume)
            if (self.run_dir / "checkpoints").is_dir():
                remove_stale_temporaries(self.run_dir / "checkpoints")  # of a write that a kill interrupted
        elif (self.run_dir / "checkpoints" / "last.pt").exists():  # never overwrite another run's checkpoints
            raise ConfigError(reused_run_dir(self.run_dir))
        self.curriculum.advance(0, self.env)

    # ---- the loop ------------------------------------------------------------------------------
    def run(self, on_finish=None) -> dict:
        """Train to collector.total_frames, batch by batch; a stop request (`request_stop`: Ctrl-C,
        SIGTERM) ends the run after its batch with last.pt saved. `on_finish(summary)`, called once a run
        has finished (not when stopped), returns scalars logged at the last frame (train.py's report)."""
        cfg, t = self.cfg, self.cfg.train
        wall0 = time.perf_counter()
        total = int(cfg.collector.total_frames)
        if total <= self.frames:
            return self.summary()
        log = RunLogger(cfg, self.run_dir, resumed=self.resumed_from is not None)
        evals, checkpoints = _Every(t.eval.every_frames, self.frames), _Every(t.checkpoint.every_frames, self.frames)
        bar = Progress(t.logger.progress, total, self.frames)
        batches = self._batches(total - self.frames)
        self.interrupted = False
        stream = StopRequests(self).iterate(batches)
        if self.frames == 0 and cfg.agent.get("init_policy") and self.selection.eval_set is not None:
            rec = {"frames": 0, **self._evaluate(log)}  # the starting policy: best.pt is never worse than it
            self.history.append(rec)
            log.scalars(rec, 0)
        t0 = time.perf_counter()
        try:
            for is_demo, batch in stream:
                times = {"time/collect": time.perf_counter() - t0}
                self.frames += batch.numel()
                ep = episode_stats(batch)
                # demonstrations run at the curriculum's final distance (Imitation.batches) and do not advance it
                dist = self.curriculum.final_distance if is_demo else self.curriculum.advance(ep["episodes"], self.env)
                t0 = time.perf_counter()
                if self.imitation is not None:  # BC targets: the demonstrator's frames, with imitation.label all
                    self.imitation.label(batch, is_demo)
                flat = self.her(batch.select(*self.keys))
                if flat.shape[0]:
                    self.replay.extend(flat.exclude("her_source"))
                    if self.imitation is not None:
                        self.imitation.store(flat)
                times["time/store"] = time.perf_counter() - t0
                if not is_demo:
                    self.ou.step(batch.numel())
                t0 = time.perf_counter()
                logs = self._updates()
                pretrain = {}
                if is_demo and self.frames >= self.imitation.frames:  # the last demonstration batch: then evaluated
                    pretrain = self.imitation.after_demonstrations(self.opt_actor, self.loss)
                times["time/update"] = time.perf_counter() - t0
                self.actor.eval()
                rec = self._record(batch.numel(), dist, is_demo, ep, logs, times) | pretrain
                if (evals.due(self.frames) or self.frames >= total or pretrain) and self.selection.eval_set is not None:
                    rec.update(self._evaluate(log))
                self.history.append(rec)
                log.scalars(rec, self.frames)
                if checkpoints.due(self.frames) or self.frames >= total:
                    self.save("last.pt", with_replay=bool(t.checkpoint.save_replay))
                bar.update(batch.numel(), rec, dist)
                t0 = time.perf_counter()
                if self.frames >= total:  # finished (a stop asked for during the last batch changes nothing)
                    self.interrupted, self.stop_signal = False, None
                    break
                if self.interrupted:  # Ctrl-C / SIGTERM: stop at a batch boundary with everything saved
                    self.save("last.pt", with_replay=bool(t.checkpoint.save_replay))
                    print(f"\nstopped at {self.frames} frames; checkpoints/last.pt saved: continue with "
                          f"python train.py resume={shlex.quote(str(self.run_dir))}", file=sys.stderr)
                    break
        finally:
            stream.close()  # puts the previous signal handlers back
            batches.close()
            bar.close()
        s = self.summary() | {"wall_s": time.perf_counter() - wall0}
        if on_finish is not None and not self.interrupted:
            log.scalars(on_finish(s), self.frames)
        if log.enabled:
            log.finish(cfg, s, self.frames)
            run_figures(self.run_dir, lambda: policy_map_figure(self.actor, self.net, self.device,
                                                                title=f"{self.frames} frames"))
        return s

    def _batches(self, remaining: int):
        """(is_demo, batch) pairs: first the demonstrator's frames still owed (imitation.frames, counted in
        self.frames, so a resume continues them), then the policy's."""
        im = self.imitation
        n_demo = im.owed(self.frames, remaining) if im is not None else 0
        if n_demo > 0:
            for batch in im.batches(self.train_env, self.frames, remaining, self.curriculum.final_distance):
                yield True, batch
            self.her.reset()  # the envs restart with the policy's collector: drop unfinished demo episodes
            self.curriculum.advance(0, self.env)
            remaining -= n_demo
        if remaining <= 0:
            return
        policy = im.policy(self.explore) if im is not None else self.explore
        collector = make_collector(self.cfg, self.train_env, policy, remaining, self.device)
        try:
            for batch in collector:
                yield False, batch
        finally:
            collector.shutdown()

    def _updates(self) -> list[dict]:
        """collector.updates_per_batch gradient updates, once the buffer holds warmup_transitions and a batch."""
        c = self.cfg.collector
        per_item = int(self.cfg.replay.seq_len) if self.net.recurrent else 1  # windows hold seq_len learning steps
        if len(self.replay) * per_item < max(int(c.warmup_transitions), int(self.cfg.agent.batch_size)):
            return []
        logs = [self.update() for _ in range(int(c.updates_per_batch))]
        self.check_finite()  # before the actor collects or is evaluated
        return logs

    def _record(self, n: int, dist: float, is_demo: bool, ep: dict, logs: list, times: dict) -> dict:
        """The iteration's scalars: counters, the finished episodes (the demonstrator's logged apart from
        the policy's), the updates' means and where the time went."""
        rec = {"frames": self.frames, "episodes": self.curriculum.episodes, "curriculum_distance": dist,
               "demo": float(is_demo), "noise_scale": float(self.ou.eps), "replay_size": len(self.replay), **times,
               "time/frames_per_s": n / max(times["time/collect"], 1e-9),
               "time/updates_per_s": len(logs) / max(times["time/update"], 1e-9) if logs else 0.0}
        rec.update({f"{'demo_' if is_demo else ''}episode_{k}": ep[k] for k in ("success", "return", "length") if k in ep})
        rec.update(mean_logs(logs))
        if logs:
            rec["time/sample"] = rec.pop("t_sample") * len(logs)
            rec["time/update"] -= rec["time/sample"]
        return rec

    def _evaluate(self, log) -> dict:
        """Evaluate on the fixed set (eval/, eval_target/) and write best.pt if it is the best so far."""
        rec, best = self.selection.evaluate(self.actor, self.loss)
        log.figure("eval/policy_map", lambda: policy_map_figure(self.actor, self.net, self.device,
                                                                title=f"{self.frames} frames"), self.frames)
        if best:
            self.save("best.pt", with_replay=False)
        return rec

    # ---- one gradient step ----------------------------------------------------------------------
    def update(self) -> dict:
        t0 = time.perf_counter()
        batch = self.replay.sample()
        t_sample = time.perf_counter() - t0
        self.loss.train()
        coef = float(self.cfg.agent.preact_l2)
        head = policy_head(self.actor)
        record = head.recording_pre_activation() if coef else contextlib.nullcontext([])
        mask = batch.get("loss_mask") if self.net.recurrent else None  # windows [B, W]: the learning steps
        with record as pre_activations:
            out = self.loss(batch)
        td3 = self.cfg.agent.loss == "td3"
        value_loss = out["loss_qvalue"] if td3 else out["loss_value"]
        # TD3 delays the actor and target updates; its actor loss (like DDPG's) sees detached critic
        # parameters, so one backward of the sum gives both gradients.
        actor_step = not td3 or self.updates % int(self.cfg.agent.td3.actor_delay) == 0
        learn_actor = actor_step and self.updates >= int(self.cfg.agent.get("critic_warmup", 0))
        self.opt_critic.zero_grad(set_to_none=True)
        self.opt_actor.zero_grad(set_to_none=True)
        total, bc = value_loss, None
        if learn_actor:
            total = total + out["loss_actor"]
            if coef:
                # keeps tanh/sigmoid out of saturation (a saturated actor gets no gradient: bang-bang policies)
                # the loss's own actor forward on this batch (one, with grad); recomputed if not exactly one
                if mask is not None:  # a recurrent actor's outputs exist only in the loss's sequence pass
                    if len(pre_activations) != 1:
                        raise RuntimeError(f"recurrent actor: expected one recorded actor pass, got "
                                           f"{len(pre_activations)}")
                    w = mask[..., None].to(pre_activations[0].dtype).expand_as(pre_activations[0])
                    total = total + coef * (pre_activations[0].pow(2) * w).sum() / w.sum().clamp(min=1)
                else:
                    pre = (pre_activations[0] if len(pre_activations) == 1
                           else head.pre_activation(*[batch.get(k) for k in self.net.in_keys]))
                    total = total + coef * pre.pow(2).mean()
            bc = self.imitation.loss(batch) if self.imitation is not None else None
            if bc is not None:
                total = total + bc[0]
        self.check_finite({"critic loss": float(value_loss.detach()), "actor loss": float(out["loss_actor"].detach())})
        total.backward()
        self.opt_critic.step()
        if learn_actor:
            self.opt_actor.step()
        if actor_step:  # during the critic's warm-up the targets still follow (the actor's stays where it is)
            self.target_updater.step()
        td_error = batch.get("td_error")
        if mask is not None:  # a window's priority: its largest TD error over the steps it learns on
            td_error = td_error * mask
            if hasattr(self.replay, "update_priority"):
                self.replay.update_priority(batch.get("index")[:, 0], td_error.amax(-1))
            td_error = td_error.sum() / mask.sum().clamp(min=1)
        elif hasattr(self.replay, "update_tensordict_priority"):
            self.replay.update_tensordict_priority(batch)
        self.updates += 1
        rec = {"actor_loss": out["loss_actor"].item(), "critic_loss": value_loss.item(),
               "td_error": td_error.mean().item(), "t_sample": t_sample,
               "q_mean": out["pred_value"].mean().item() if "pred_value" in out.keys() else float("nan")}
        if bc is not None:
            rec["bc_loss"] = bc[1].item()
        return rec

    def check_finite(self, losses: dict | None = None):
        """Stop the run in one line when a loss or a network weight is NaN or infinite (finite.check_finite)."""
        check_finite((self.actor, self.critic, self.loss), losses, self.updates, self.frames, self.run_dir,
                     self.cfg.agent)

    # ---- checkpoints --------------------------------------------------------------------------
    def state(self, with_replay: bool) -> dict:
        s = {"meta": self.env.meta, "net": self.net.to_dict(), "actor": self.actor.module.state_dict(),
             "loss": self.loss.state_dict(), "opt_actor": self.opt_actor.state_dict(),
             "opt_critic": self.opt_critic.state_dict(), "ou": self.ou.state_dict(),
             "curriculum": self.curriculum.state_dict(), "rng": rng_state(self.env), "frames": self.frames,
             "updates": self.updates, **self.selection.state_dict(),
             "config": OmegaConf.to_container(self.cfg, resolve=True), "run_dir": str(self.run_dir)}
        if self.overrides is not None:
            s["overrides"] = list(self.overrides)
        if with_replay:
            s["replay"] = replay_state(self.replay)
            s.update(self.imitation.state_dict() if self.imitation is not None else {})
        return s

    def save(self, name: str, with_replay: bool):
        self.check_finite()  # a NaN checkpoint is never written, so the last good one stays
        save_checkpoint(self.run_dir / "checkpoints" / name, self.state(with_replay))

    def load(self, path):
        """Continue from a training checkpoint (resume.check_resume refuses a foreign one)."""
        ck = load_checkpoint(path, map_location=self.device)
        check_resume(ck, path, self.env.meta, self.net.to_dict(), self.cfg.agent.get("loss"))
        self.loss.load_state_dict(ck["loss"])
        for opt, key, lr in ((self.opt_actor, "opt_actor", self.cfg.agent.lr_actor),
                             (self.opt_critic, "opt_critic", self.cfg.agent.lr_critic)):
            opt.load_state_dict(ck[key])
            for group in opt.param_groups:  # Adam's moments carry on; the learning rate is this config's
                group["lr"] = float(lr)
        self.ou.load_state_dict(ck["ou"])
        self.curriculum.load_state_dict(ck["curriculum"])
        self.frames, self.updates = ck["frames"], ck["updates"]
        self.selection.load_state_dict(ck)
        if "replay" in ck:
            load_replay_state(self.replay, ck["replay"])
        if self.imitation is not None:
            self.imitation.load_state_dict(ck)
        set_rng_state(ck["rng"], self.env)
        self.resumed_from = ck["path"]
        if self.overrides is None:
            self.overrides = ck.get("overrides")
        source = Path(ck["path"]).resolve()
        if source.parent.name == "checkpoints":  # carry on in the run's own dir (TensorBoard, last.pt, best.pt)
            self.run_dir = source.parent.parent

    def request_stop(self, signum: int | None = None):
        """Stop after the batch in progress and save last.pt (what Ctrl-C and SIGTERM call, with
        their signal number: train.py then exits with 128 + it, as a killed process would)."""
        self.interrupted = True
        self.stop_signal = signum

    def summary(self) -> dict:
        evals = [h for h in self.history if "eval/success_rate" in h]
        best = self.selection.best_success
        s = {"frames": self.frames, "updates": self.updates, "episodes": self.curriculum.episodes,
             "replay_size": len(self.replay), "best_actor": self.selection.best_actor,
             "best_eval_success": best if best >= 0 else None,  # None: no evaluation ran
             "run_dir": str(self.run_dir), "interrupted": self.interrupted, "stop_signal": self.stop_signal}
        if evals:
            s["final_eval_success"] = evals[-1]["eval/success_rate"]
            s["final_eval_arrival_time"] = evals[-1]["eval/mean_arrival_time"]
        return s


def train(cfg, run_dir=None, overrides=None, on_finish=None) -> dict:
    """Train from a composed config; returns a summary dict (frames, updates, eval success, run_dir).
    `overrides`: the command line's overrides, saved in the checkpoints for `resume=<run dir>`;
    `on_finish`: see Trainer.run."""
    tr = Trainer(cfg, run_dir, overrides)
    out = tr.run(on_finish)
    out["history"] = tr.history
    return out
