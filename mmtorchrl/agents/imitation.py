"""Imitation of a classical controller, one opt-in component (conf/imitation/; None when off).

A demonstrator (a kind of mmtorchrl.controllers.baselines) collects the first `imitation.frames`
frames; with `imitation.label` it then labels the policy's own states with its clean action
(DAgger-style); behaviour cloning (`imitation.bc_weight`) pulls the actor towards those labels
beside the DDPG/TD3 actor loss (TD3+BC style), optionally from a buffer of its own
(`imitation.bc_capacity`) and with pure-BC pretraining once the demonstrations are in
(`imitation.pretrain_updates`). The training loop calls it at six points:

- `batches(...)`: the demonstrator's batches, before the policy's own;
- `policy(explore)`: the policy that then collects (labelled by the demonstrator with `label`);
- `label(batch, is_demo)`: before storing, the "demo" flag and "demo_action" (BC's target);
- `store(windows)`: a recurrent actor's replay windows, as they enter the replay (BC's own buffer keeps
  the real ones with a labelled step);
- `loss(batch)`: the behaviour-cloning term of the actor loss;
- `after_demonstrations(...)`: the BC pretraining, after the last demonstration batch.

A recurrent actor (agent.memory=gru) clones on windows: it runs each window as one sequence from a
zero state (as the TD3 loss does) and BC averages over the labelled steps it learns on (`loss_mask`),
so its memory learns from the demonstrator's whole history, not one step. A demonstrator with memory
of its own (the explorer) is the one whose actions a recurrent actor can match.
"""
from __future__ import annotations

import re

import torch
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import set_recurrent_mode

from mmtorchrl.agents.checkpoint import load_replay_state, replay_state
from mmtorchrl.agents.factories import make_collector, ou_noise, replay_items
from mmtorchrl.config_rules import check_given
from mmtorchrl.errors import ConfigError, shown

DEMO_KEYS = ["demo", "demo_action"]  # stored with imitation on: the label flag and the demonstrator's clean action


class DemoActor(TensorDictModuleBase):
    """A classical baseline (mmtorchrl.controllers.baselines: the geodesic planner in maps) as a collector
    policy: writes its clean action to "demo_action" (the behaviour-cloning target) and to "action"
    (which the OU module after it perturbs)."""

    def __init__(self, baseline, in_keys):
        super().__init__()
        self.baseline = baseline
        self.in_keys = list(in_keys)
        self.out_keys = ["action", "demo_action"]

    def forward(self, td):
        self.baseline(td)
        td.set("demo_action", td.get("action").clone())
        return td


def make_demonstrator(cfg, env) -> DemoActor:
    """The classical baseline named by imitation.demonstrator (a kind of mmtorchrl.controllers.baselines) as a
    DemoActor. Build it once per run: `dp` solves its table here (seconds)."""
    from mmtorchrl.controllers.baselines import make_baseline
    from mmtorchrl.controllers.params import BaselineParams
    from mmtorchrl.names import BASELINE_KINDS

    im = cfg.imitation
    kind = str(im.get("demonstrator", "auto"))
    keys = ["pose", "desired_goal"] + (["time"] if env.task.name == "timed_arrival" else []) + (
        ["step_count"] if kind == "explorer" else [])  # the explorer forgets its map where an episode starts
    if kind not in BASELINE_KINDS:
        raise ConfigError(f"imitation.demonstrator: unknown baseline kind {shown(kind)}; "
                          f"allowed: {', '.join(BASELINE_KINDS)}")
    params = {k: v for k, v in (im.get("demonstrator_params") or {}).items()
              if v is not None}  # BaselineParams fields (null: the default)
    check_given(BaselineParams, params, "imitation.demonstrator_params")
    dp = {k: v for k, v in (im.get("dp") or {}).items() if v is not None}  # DPSettings fields
    settings = None
    if dp:
        from mmtorchrl.controllers.dp import DPSettings

        check_given(DPSettings, dp, "imitation.dp")
        if kind != "dp" or env.prepared_map is not None:
            raise ConfigError(f"imitation.dp: the free-space DP's table, for imitation.demonstrator=dp in "
                              f"world=free_space; got demonstrator={shown(kind)} in world={shown(env.world)}; "
                              f"allowed there: all fields null")
    try:  # the settings' cross-field checks name evaluate's nodes (baseline.*, dp.*): here they are imitation's
        if dp:
            settings = DPSettings.resolve(env.task.name, env.params, **dp)
        return DemoActor(make_baseline(env, kind, dp_settings=settings, **params), keys)
    except ConfigError as exc:
        msg = re.sub(r"\bbaseline\.", "imitation.demonstrator_params.", str(exc))
        raise ConfigError(re.sub(r"\bdp\.", "imitation.dp.", msg)) from None


def make_imitation(cfg, env, actor, device="cpu", recurrent: bool = False) -> Imitation | None:
    """The run's Imitation from cfg.imitation, or None when it is off (no demonstrations, no labels);
    settings that need what is off are one-line errors. (Ranges: config_rules.TRAIN_RULES.) `recurrent`:
    the actor is agent.memory's (BC on replay windows; BC's own buffer holds windows)."""
    im = cfg.get("imitation") or {}
    frames, label = int(im.get("frames", 0) or 0), bool(im.get("label", False))
    bc_weight = float(im.get("bc_weight", 0.0) or 0.0)
    capacity = int(im.get("bc_capacity", 0) or 0)
    pretrain = int(im.get("pretrain_updates", 0) or 0)
    if bc_weight > 0 and frames == 0 and not label:
        raise ConfigError(f"imitation.bc_weight: behaviour cloning needs imitation.frames > 0 or "
                          f"imitation.label=true; got {bc_weight} with {frames} demonstration frames")
    if capacity > 0 and not bc_weight:
        raise ConfigError(f"imitation.bc_capacity: a behaviour-cloning buffer needs imitation.bc_weight > 0; got "
                          f"{capacity} with bc_weight {bc_weight}; allowed: 0 or bc_weight > 0")
    if pretrain and (capacity <= 0 or frames == 0):
        raise ConfigError(f"imitation.pretrain_updates: pretraining on the demonstrations needs imitation.frames > 0 "
                          f"and imitation.bc_capacity > 0 (with imitation.bc_weight > 0); got {pretrain} with "
                          f"{frames} demonstration frames and bc_capacity {capacity}")
    if frames == 0 and not label:
        return None
    buffer = None
    if capacity > 0:  # BC's own uniform batch of labelled real transitions (recurrent: windows of them)
        items, batch = replay_items(cfg, capacity, recurrent)  # counted in steps, as the replay's
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(items, device=device), batch_size=batch)
    return Imitation(cfg, env, actor, frames, label, bc_weight, buffer, pretrain, device, recurrent)


class Imitation:
    """Demonstrations, demonstrator labels and behaviour cloning of one run (`make_imitation`)."""

    keys = DEMO_KEYS  # what the replay buffer stores beside the transitions

    def __init__(self, cfg, env, actor, frames: int, label: bool, bc_weight: float, buffer, pretrain_updates: int,
                 device="cpu", recurrent: bool = False):
        self.cfg, self.env, self.actor, self.device = cfg, env, actor, device
        self.recurrent = recurrent  # BC on windows [B, W] (SequenceRelabeller's), the actor run as a sequence
        self.frames = frames  # imitation.frames: the demonstrator's, counted in collector.total_frames
        self.label_own = label  # imitation.label: the demonstrator labels the policy's own states too
        self.bc_weight = bc_weight
        self.buffer = buffer  # imitation.bc_capacity > 0: BC's own buffer, else None (BC from the replay batch)
        self.pretrain_updates = pretrain_updates
        self._demonstrator = None

    def demonstrator(self) -> DemoActor:
        """Built on first use and shared by the demonstrations and the labels (one DP table solve, not two)."""
        if self._demonstrator is None:
            self._demonstrator = make_demonstrator(self.cfg, self.env)
        return self._demonstrator

    def owed(self, frames: int, remaining: int) -> int:
        """Demonstration frames still to collect when the run is at `frames` with `remaining` to go
        (a resume continues them)."""
        return max(0, min(self.frames - frames, remaining))

    def batches(self, train_env, frames: int, remaining: int, distance: float):
        """The demonstrator's batches (+ OU noise of the fixed scale imitation.noise) until the run holds
        imitation.frames, its targets at `distance` (the curriculum's final one) from the first reset on."""
        n = self.owed(frames, remaining)
        if n <= 0:
            return
        self.env.max_target_distance = distance
        scale = float(self.cfg.imitation.noise)
        policy = TensorDictSequential(self.demonstrator(), ou_noise(self.cfg, train_env.action_spec, scale, scale, 1,
                                                                    self.device))
        collector = make_collector(self.cfg, train_env, policy, n, self.device)
        try:
            for batch in collector:
                yield batch
                frames += batch.numel()
                if frames >= self.frames:
                    break
        finally:
            collector.shutdown()

    def policy(self, explore):
        """The policy collecting after the demonstrations: `explore`, with imitation.label run after the
        demonstrator on the same tensordict, which labels each of the policy's own states with its clean
        action ("demo_action"); the policy then overwrites "action"."""
        return TensorDictSequential(self.demonstrator(), explore) if self.label_own else explore

    def label(self, batch, is_demo: bool):
        """The "demo" flag (BC's target is there) and "demo_action" of a collected batch, before it is
        stored; labelled frames also go to BC's own buffer (real transitions only, no hindsight copies)."""
        labelled = is_demo or self.label_own
        batch.set("demo", torch.full((*batch.shape, 1), labelled, dtype=torch.bool, device=batch.device))
        if not labelled:
            batch.set("demo_action", torch.zeros_like(batch.get("action")))
        elif self.buffer is not None and not self.recurrent:  # a recurrent actor's go in as windows (store)
            self.buffer.extend(batch.reshape(-1).select(*self.actor.in_keys, "demo_action"))
        return batch

    def store(self, windows):
        """A recurrent actor's replay windows [M, W] as they enter the replay: with BC's own buffer, the real
        ones (no hindsight copies) with a labelled step to learn on go to it too."""
        if self.buffer is None or not self.recurrent or not windows.shape[0]:
            return
        keep = self._labelled(windows).any(-1)
        if bool(keep.any()):
            keys = [k for k in self.actor.in_keys if k in windows.keys()]
            self.buffer.extend(windows[keep].select(*keys, "is_init", *DEMO_KEYS, "loss_mask", "relabelled"))

    @staticmethod
    def _labelled(windows):
        """[M, W] bool: the steps of windows that BC learns on (labelled, learned on, real)."""
        demo = windows.get("demo")[..., 0]
        return demo & windows.get("loss_mask") & ~windows.get("relabelled")[..., 0]

    def bc_error(self, batch):
        """Behaviour cloning on labelled real transitions (not hindsight copies, whose goal the
        demonstrator never aimed at): the mean squared distance of the actor's action from the
        demonstrator's clean action. The transitions are the replay batch's labelled ones, or with a
        buffer of its own a uniform batch of it; a recurrent actor's are windows, run as sequences from a
        zero state, the error averaged over their labelled learning steps. None when there is no labelled
        transition."""
        if self.buffer is not None:
            if not len(self.buffer):
                return None
            batch = self.buffer.sample()
        elif "demo" not in batch.keys():
            return None
        if self.recurrent:
            mask = self._labelled(batch)
            if not bool(mask.any()):
                return None
            keys = [k for k in self.actor.in_keys if k in batch.keys()]
            with set_recurrent_mode(True):
                a = self.actor(batch.select(*keys).clone(False)).get("action")
            return (a - batch.get("demo_action").to(a.dtype)).pow(2).sum(-1)[mask].mean()
        labelled = batch  # BC's own buffer holds labelled real transitions only
        if self.buffer is None:
            mask = batch.get("demo").reshape(-1) & ~batch.get("relabelled").reshape(-1)
            if not bool(mask.any()):
                return None
            labelled = batch.select(*self.actor.in_keys, "demo_action")[mask]
        a = self.actor.module(*[labelled.get(k) for k in self.actor.in_keys])
        return (a - labelled.get("demo_action").to(a.dtype)).pow(2).sum(-1).mean()

    def loss(self, batch):
        """(imitation.bc_weight x the BC error, the BC error) for the actor loss of this batch, or None
        (BC off, or nothing labelled)."""
        if not self.bc_weight:
            return None
        bc = self.bc_error(batch)
        return None if bc is None else (self.bc_weight * bc, bc)

    def after_demonstrations(self, opt_actor, loss_module) -> dict:
        """imitation.pretrain_updates pure behaviour-cloning steps of the actor (its optimizer, uniform
        batches of BC's buffer), then the loss's target actor set to the actor. Returns
        {"bc_pretrain_loss": the last BC error}, {} without pretraining."""
        if not self.pretrain_updates:
            return {}
        self.actor.train()
        bc = torch.tensor(float("nan"))
        for _ in range(self.pretrain_updates):
            bc = self.bc_error(None)
            if bc is None:  # BC's buffer is still empty (a recurrent actor's windows enter it as episodes end)
                break
            opt_actor.zero_grad(set_to_none=True)
            bc.backward()
            opt_actor.step()
        with torch.no_grad():
            loss_module.target_actor_network_params.data.update_(loss_module.actor_network_params.data)
        self.actor.eval()
        return {"bc_pretrain_loss": float(bc.item())}

    def state_dict(self) -> dict:
        """BC's own buffer (for last.pt), {} without one."""
        return {} if self.buffer is None else {"bc_replay": replay_state(self.buffer)}

    def load_state_dict(self, state: dict):
        if "bc_replay" in state and self.buffer is not None:
            load_replay_state(self.buffer, state["bc_replay"])
