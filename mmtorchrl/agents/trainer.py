"""The DDPG/TD3 + prioritized hindsight replay training loop (train.py calls `train(cfg)`).

Each iteration: collect a [num_envs, T] batch with OU noise -> count finished episodes (curriculum,
success, return) -> relabel finished episodes and extend the prioritized buffer -> a fixed number
of gradient updates, each followed by a priority update and a soft target update -> log, evaluate
on the fixed set, checkpoint.
"""
from __future__ import annotations

import contextlib
import math
import random
import shlex
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from mmtorchrl.agents.checkpoint import (
    finite_state,
    load_checkpoint,
    load_replay_state,
    remove_stale_temporaries,
    replay_state,
    reused_run_dir,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from mmtorchrl.agents.curriculum import DistanceCurriculum
from mmtorchrl.agents.factories import (
    make_actor_critic,
    make_collector,
    make_exploration_policy,
    make_loss,
    make_net_config,
    make_optimizer,
    make_relabeller,
    make_replay_buffer,
    make_train_env,
    replay_keys,
)
from mmtorchrl.agents.imitation import make_imitation
from mmtorchrl.agents.selection import make_selection, policy_map_figure
from mmtorchrl.agents.shaping import make_shaping
from mmtorchrl.config_rules import TRAIN_RULES, check_config
from mmtorchrl.envs.factory import make_env
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.obstacles import set_num_threads

# default curriculum decay in episodes: the paper's 5000 / 20000 (translator) scaled down 5x for CPU budgets
CURRICULUM_T_D = {"full_control": 1000.0, "rotor": 1000.0, "translator": 4000.0}


def _frames_of(path) -> str:
    try:
        return str(load_checkpoint(path, mmap=True)["frames"])
    except ConfigError:
        return "?"


def seed_everything(seed: int):
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def _episode_stats(batch) -> dict:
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


def _same(a, b) -> bool:
    """Equal, numbers to float rounding (a checkpoint's lam is recomputed from D_t)."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def _resume_command(ck: dict, path) -> str:
    """The hint after a refused resume: the checkpoint carries the run's own overrides."""
    return f"; `python train.py resume={path}` continues it with its own settings"


class NonFiniteError(ConfigError):
    """Training produced a NaN or infinite loss or parameter (e.g. a learning rate far too large)."""


class Trainer:
    """Owns every training object; `run()` trains to cfg.collector.total_frames."""

    def __init__(self, cfg, run_dir=None, overrides=None):
        check_config(cfg, TRAIN_RULES)  # bad numbers fail here, in one line, before any work
        self.cfg = cfg
        t = cfg.train
        if t.threads:
            set_num_threads(int(t.threads))
        seed = int(cfg.env.seed)
        seed_everything(seed)
        self.run_dir = Path(run_dir or ".").resolve()
        # the launch's command-line overrides, saved in every checkpoint: `resume=<run dir>` alone relaunches with them
        self.overrides = [str(o) for o in overrides] if overrides is not None else None
        self.env = make_env(cfg)
        self.device = self.env.device
        self.train_env = make_train_env(self.env)
        self.net = make_net_config(cfg, self.env)
        self.actor, self.critic = make_actor_critic(self.net, self.device)
        self.explore, self.ou = make_exploration_policy(cfg, self.actor, self.train_env.action_spec, self.device)
        self.loss, self.target_updater = make_loss(cfg, self.actor, self.critic, self.train_env.action_spec)
        self.opt_actor, self.opt_critic = make_optimizer(cfg, self.loss)
        self.replay = make_replay_buffer(cfg, self.device)
        self.imitation = make_imitation(cfg, self.env, self.actor, self.device)  # conf/imitation/, None when off
        self.keys = replay_keys(self.net, self.imitation.keys if self.imitation else ())
        self.her = make_relabeller(cfg, self.env)
        self.shaping = make_shaping(cfg, self.env)  # agent.shaping: the critic's targets, not the env's reward
        c = t.curriculum
        T_d = float(c.T_d) if c.T_d else CURRICULUM_T_D[self.env.motor]
        self.curriculum = DistanceCurriculum(self.env.world_size, float(c.T_s), float(c.T_e), T_d,
                                             enabled=bool(c.enabled), min_distance=2 * self.env.task.threshold)
        self.frames = 0
        self.updates = 0
        self.history = []  # per-iteration scalars (also what tests read)
        self.resumed_from = None
        self.interrupted = False  # set by request_stop (Ctrl-C, SIGTERM): run() stops after its batch
        self.stop_signal = None  # the signal that asked for it (None: request_stop() from code)
        self.selection = make_selection(cfg, self.env, self.actor, self.curriculum.final_distance)  # best.pt
        if cfg.get("resume"):
            self.load(cfg.resume)
            if (self.run_dir / "checkpoints").is_dir():
                remove_stale_temporaries(self.run_dir / "checkpoints")  # of a write that a kill interrupted
        elif (self.run_dir / "checkpoints" / "last.pt").exists():  # never overwrite another run's checkpoints
            raise ConfigError(reused_run_dir(self.run_dir))
        self.curriculum.advance(0, self.env)

    # ---- checkpoints --------------------------------------------------------------------------
    def state(self, with_replay: bool) -> dict:
        s = {
            "meta": self.env.meta, "net": self.net.to_dict(), "actor": self.actor.module.state_dict(),
            "loss": self.loss.state_dict(), "opt_actor": self.opt_actor.state_dict(),
            "opt_critic": self.opt_critic.state_dict(), "ou": self.ou.state_dict(),
            "curriculum": self.curriculum.state_dict(), "rng": rng_state(self.env), "frames": self.frames,
            "updates": self.updates, **self.selection.state_dict(), "config": OmegaConf.to_container(self.cfg, resolve=True), "run_dir": str(self.run_dir),
        }
        if self.overrides is not None:
            s["overrides"] = list(self.overrides)
        if with_replay:
            s["replay"] = replay_state(self.replay)
            if self.imitation is not None:
                s.update(self.imitation.state_dict())
        return s

    def save(self, name: str, with_replay: bool):
        self.check_finite()  # a NaN checkpoint is never written, so the last good one stays
        save_checkpoint(self.run_dir / "checkpoints" / name, self.state(with_replay))

    def check_finite(self, losses: dict | None = None):
        """Stop the run with one line when a loss or a network weight is NaN or infinite; the last
        checkpoint written (every one is checked before it is written) is the last good state."""
        bad = {k: v for k, v in (losses or {}).items() if not math.isfinite(v)}
        if not bad and finite_state(self.actor, self.critic, self.loss):
            return
        what = (", ".join(f"{k} {v}" for k, v in bad.items()) + f" in update {self.updates + 1}" if bad
                else f"network weights after update {self.updates}")
        last = self.run_dir / "checkpoints" / "last.pt"
        kept = f"checkpoints/last.pt (frame {_frames_of(last)}) is the last good state" if last.exists() else \
            "no checkpoint was written"
        raise NonFiniteError(f"training: non-finite {what} (frame {self.frames}); stopped, "
                             f"{kept}; lower agent.lr_actor={self.cfg.agent.lr_actor} / "
                             f"agent.lr_critic={self.cfg.agent.lr_critic}")

    def load(self, path):
        ck = load_checkpoint(path, map_location=self.device)
        missing = [k for k in ("loss", "opt_actor", "opt_critic", "ou", "curriculum", "rng", "frames") if k not in ck]
        if missing:
            raise ConfigError(f"resume: {ck['path']!r} is a policy file (shipped or exported), not a training "
                              f"checkpoint: it lacks {', '.join(missing)}; resume from a run's checkpoints/last.pt")
        fields = {"motor": "motor", "R": "motor.R", "lam": "env.lam", "world": "world", "periodic": "world.periodic",
                  "task": "task", "W": "env.sensor_size"}  # what the run (and its dir name) is
        for k, field in fields.items():
            was, now = ck["meta"].get(k), self.env.meta.get(k)
            if was is not None and not _same(was, now):
                raise ConfigError(f"resume: checkpoint trained {field}={was!r}, config has "
                                  f"{field}={now!r}{_resume_command(ck, path)}")
        # the networks and the loss must be the ones the state was saved from (else a shape error deep in tensordict)
        theirs, ours = ck.get("net") or {}, self.net.to_dict()
        ck_loss = ((ck.get("config") or {}).get("agent") or {}).get("loss")
        pairs = [(f"agent.{k}" if k in ("encoder", "target_units", "merge_units", "mlp_hidden", "mirror") else k, theirs[k], ours[k])
                 for k in ours if k in theirs and k != "channels_last"]  # channels_last: memory layout only
        pairs.append(("agent.loss", ck_loss, self.cfg.agent.get("loss")))
        for key, was, now in pairs:
            if was is not None and was != now:
                raise ConfigError(f"resume: checkpoint trained {key}={was!r}, config has {key}={now!r}"
                                  f"{_resume_command(ck, path)}")
        self.loss.load_state_dict(ck["loss"])
        for opt, lr in ((self.opt_actor, self.cfg.agent.lr_actor), (self.opt_critic, self.cfg.agent.lr_critic)):
            opt.load_state_dict(ck["opt_actor" if opt is self.opt_actor else "opt_critic"])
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

    # ---- one gradient step ----------------------------------------------------------------------
    def update(self) -> dict:
        t0 = time.perf_counter()
        batch = self.replay.sample()
        t_sample = time.perf_counter() - t0
        if self.shaping is not None:
            batch = self.shaping(batch)
        self.loss.train()
        coef = float(self.cfg.agent.preact_l2)
        record = self.actor.module.recording_pre_activation() if coef else contextlib.nullcontext([])
        with torch.autocast(torch.device(self.device).type, dtype=torch.bfloat16,
                            enabled=bool(self.cfg.agent.get("bf16", False))), record as pre_activations:
            out = self.loss(batch)
        td3 = self.cfg.agent.loss == "td3"
        value_loss = out["loss_qvalue"] if td3 else out["loss_value"]
        # TD3 delays the actor and target updates; its actor loss (like DDPG's) sees detached critic
        # parameters, so one backward of the sum gives both gradients.
        actor_step = not td3 or self.updates % int(self.cfg.agent.td3.actor_delay) == 0
        self.opt_critic.zero_grad(set_to_none=True)
        self.opt_actor.zero_grad(set_to_none=True)
        total = value_loss
        if actor_step:
            total = total + out["loss_actor"]
            if coef:
                # keeps tanh/sigmoid out of saturation (a saturated actor gets no gradient: bang-bang policies)
                # the loss's own actor forward on this batch (one, with grad); recomputed if not exactly one
                pre = (pre_activations[0] if len(pre_activations) == 1
                       else self.actor.module.pre_activation(*[batch.get(k) for k in self.net.in_keys]))
                total = total + coef * pre.pow(2).mean()
            bc = self.imitation.loss(batch) if self.imitation is not None else None
            if bc is not None:
                total = total + bc[0]
        self.check_finite({"critic loss": float(value_loss.detach()), "actor loss": float(out["loss_actor"].detach())})
        total.backward()
        self.opt_critic.step()
        if actor_step:
            self.opt_actor.step()
            self.target_updater.step()
        if hasattr(self.replay, "update_tensordict_priority"):
            self.replay.update_tensordict_priority(batch)
        self.updates += 1
        rec = {"actor_loss": out["loss_actor"].item(), "critic_loss": value_loss.item(),
               "td_error": batch.get("td_error").mean().item(), "t_sample": t_sample,
               "q_mean": out["pred_value"].mean().item() if "pred_value" in out.keys() else float("nan")}
        if actor_step and bc is not None:
            rec["bc_loss"] = bc[1].item()
        return rec

    def _batches(self, remaining: int):
        """(is_demo, batch) pairs: first the demonstrator's frames still owed (imitation.frames, counted in
        self.frames, so a resume continues them), then the policy's."""
        im = self.imitation
        n_demo = im.owed(self.frames, remaining) if im is not None else 0
        if n_demo > 0:  # at the curriculum's final distance, which they do not advance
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

    # ---- the loop ------------------------------------------------------------------------------
    def run(self) -> dict:
        cfg, t = self.cfg, self.cfg.train
        total = int(cfg.collector.total_frames)
        writer = _writer(self.run_dir, t.logger.tensorboard)
        if writer is not None and self.resumed_from is None:
            writer.add_text("config", "```\n" + OmegaConf.to_yaml(cfg, resolve=True) + "\n```")
        remaining = total - self.frames
        if remaining <= 0:
            return self.summary()
        updates_per_batch = int(cfg.collector.updates_per_batch)
        warmup = int(cfg.collector.warmup_transitions)
        eval_every = int(t.eval.every_frames or 0)
        ckpt_every = int(t.checkpoint.every_frames or 0)
        next_eval = (self.frames // eval_every + 1) * eval_every if eval_every else math.inf
        next_ckpt = (self.frames // ckpt_every + 1) * ckpt_every if ckpt_every else math.inf
        bar = _progress(t.logger.progress, total, self.frames)
        t_start = time.perf_counter()
        frames0 = self.frames
        t_collect0 = time.perf_counter()
        batches = self._batches(remaining)
        self.interrupted = False
        stream = _stop_requests(self).iterate(batches)
        try:
            for is_demo, batch in stream:
                t_collect = time.perf_counter() - t_collect0
                self.frames += batch.numel()
                ep = _episode_stats(batch)
                # demonstrations run at the curriculum's final distance (set in _batches) and do not advance it
                dist = self.curriculum.final_distance if is_demo else self.curriculum.advance(ep["episodes"], self.env)
                t0 = time.perf_counter()
                if self.imitation is not None:  # BC targets: the demonstrator's frames, with imitation.label all
                    self.imitation.label(batch, is_demo)
                flat = self.her(batch.select(*self.keys))
                if flat.shape[0]:
                    self.replay.extend(flat.exclude("her_source"))
                t_store = time.perf_counter() - t0
                if not is_demo:
                    self.ou.step(batch.numel())
                t0 = time.perf_counter()
                logs = []
                if len(self.replay) >= max(warmup, int(cfg.agent.batch_size)):
                    for _ in range(updates_per_batch):
                        logs.append(self.update())
                    self.check_finite()  # before the actor collects or is evaluated
                pretrain = {}
                if is_demo and self.frames >= self.imitation.frames:  # the last demonstration batch: then evaluated
                    pretrain = self.imitation.after_demonstrations(self.opt_actor, self.loss)
                t_update = time.perf_counter() - t0
                self.actor.eval()
                rec = {"frames": self.frames, "episodes": self.curriculum.episodes, "curriculum_distance": dist,
                       "demo": float(is_demo),
                       "noise_scale": float(self.ou.eps), "replay_size": len(self.replay),
                       "time/collect": t_collect, "time/store": t_store, "time/update": t_update,
                       "time/frames_per_s": batch.numel() / max(t_collect, 1e-9),
                       "time/updates_per_s": len(logs) / max(t_update, 1e-9) if logs else 0.0}
                for k in ("success", "return", "length"):
                    if k in ep:  # the demonstrator's episodes are logged apart from the policy's
                        rec[f"{'demo_' if is_demo else ''}episode_{k}"] = ep[k]
                rec.update(mean_logs(logs))
                rec.update(pretrain)
                if logs:
                    rec["time/sample"] = rec.pop("t_sample") * len(logs)
                    rec["time/update"] = t_update - rec["time/sample"]
                if self.frames >= next_eval or self.frames >= total or pretrain:
                    if self.selection.eval_set is not None:
                        evaluation, best = self.selection.evaluate(self.actor, self.loss)
                        rec.update(evaluation)
                        if writer is not None:
                            writer.add_figure("eval/policy_map", policy_map_figure(
                                self.actor, self.net, self.device, title=f"{self.frames} frames"), self.frames)
                        if best:
                            self.save("best.pt", with_replay=False)
                    if self.frames >= next_eval:
                        next_eval += eval_every
                self.history.append(rec)
                _log(writer, rec, self.frames)
                if self.frames >= next_ckpt or self.frames >= total:
                    self.save("last.pt", with_replay=bool(t.checkpoint.save_replay))
                    next_ckpt += ckpt_every
                if bar is not None:
                    bar.update(batch.numel())
                    post = {"succ": f"{rec.get('episode_success', float('nan')):.2f}",
                            "D": f"{dist:.0f}", "fps": f"{(self.frames - frames0) / (time.perf_counter() - t_start):.0f}"}
                    if "eval/success_rate" in rec:
                        post["eval"] = f"{rec['eval/success_rate']:.2f}"
                    bar.set_postfix(post, refresh=False)
                t_collect0 = time.perf_counter()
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
            if bar is not None:
                bar.close()
        s = self.summary()
        if writer is not None:
            hp = {k: v for k, v in _flat(OmegaConf.to_container(cfg, resolve=True)).items()
                  if isinstance(v, (int, float, str, bool))}
            best = s["best_eval_success"]
            writer.add_hparams(hp, {"hparam/best_eval_success": float("nan") if best is None else best,
                                    "hparam/final_eval_success": s.get("final_eval_success", float("nan"))},
                               run_name="hparams")
            writer.close()
            self._figures()
        return s

    def _figures(self):
        """learning_curve.png (from the run's TensorBoard events, so all of a resumed run) and
        policy_map.png (the final actor) in the run dir. A figure that fails to draw costs a warning,
        not the finished run."""
        from mmtorchrl.agents.runlog import learning_curve, save_figure

        try:
            learning_curve(self.run_dir)
            save_figure(policy_map_figure(self.actor, self.net, self.device, title=f"{self.frames} frames"),
                        self.run_dir / "policy_map.png")
        except Exception as e:  # noqa: BLE001
            print(f"warning: run figures not drawn ({type(e).__name__}: {e})", file=sys.stderr)

    def request_stop(self, signum: int | None = None):
        """Stop after the batch in progress and save last.pt (what Ctrl-C and SIGTERM call, with
        their signal number: train.py then exits with 128 + it, as a killed process would)."""
        self.interrupted = True
        self.stop_signal = signum

    def summary(self) -> dict:
        evals = [h for h in self.history if "eval/success_rate" in h]
        s = {"frames": self.frames, "updates": self.updates, "episodes": self.curriculum.episodes,
             "replay_size": len(self.replay), "best_actor": self.selection.best_actor,
             "best_eval_success": self.selection.best_success if self.selection.best_success >= 0 else None,  # None: none ran
             "run_dir": str(self.run_dir),
             "interrupted": self.interrupted, "stop_signal": self.stop_signal}
        if evals:
            s["final_eval_success"] = evals[-1]["eval/success_rate"]
            s["final_eval_arrival_time"] = evals[-1]["eval/mean_arrival_time"]
        return s


class _stop_requests:
    """While training runs in the main thread, the first Ctrl-C (SIGINT) or SIGTERM (a cluster's
    pre-emption notice) asks the trainer to stop at the end of the current batch and save last.pt;
    a second Ctrl-C aborts at once. The previous handlers come back afterwards."""

    def __init__(self, trainer):
        self.trainer = trainer

    def _handler(self, signum, frame):
        if self.trainer.interrupted and signum == signal.SIGINT:
            raise KeyboardInterrupt
        print(f"\n{signal.Signals(signum).name}: stopping after this batch and saving checkpoints/last.pt "
              "(Ctrl-C again to abort without saving)", file=sys.stderr)
        self.trainer.request_stop(signum)

    def iterate(self, batches):
        if threading.current_thread() is not threading.main_thread():
            yield from batches
            return
        sigs = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.signal(s, self._handler) for s in sigs}
        try:
            yield from batches
        finally:
            for s, h in previous.items():
                signal.signal(s, h)


def train(cfg, run_dir=None, overrides=None) -> dict:
    """Train from a composed config; returns a summary dict (frames, updates, eval success, run_dir).
    `overrides`: the command line's overrides, saved in the checkpoints for `resume=<run dir>`."""
    tr = Trainer(cfg, run_dir, overrides)
    out = tr.run()
    out["history"] = tr.history
    return out


# ---- logging helpers ----------------------------------------------------------------------------

def _writer(run_dir: Path, enabled: bool):
    if not enabled:
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(log_dir=str(run_dir / "tb"))


def _log(writer, rec: dict, step: int):
    if writer is None:
        return
    for k, v in rec.items():
        if k == "frames" or not isinstance(v, (int, float)) or (isinstance(v, float) and math.isnan(v)):
            continue
        tag = k if "/" in k else f"train/{k}"
        writer.add_scalar(tag, v, step)


def _progress(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="frame", dynamic_ncols=True, smoothing=0.1)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        elif isinstance(v, (list, tuple)):
            out[key] = str(v)
        else:
            out[key] = v
    return out
