"""In-training evaluation and model selection: a fixed, seeded set of start/target pairs run by the
deterministic policy (FixedEvalSet), the rule that picks best.pt from its evaluations (ModelSelection),
and the Fig. 2-style policy map (actions over a grid of targets) for TensorBoard."""
from __future__ import annotations

import copy

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from mmtorchrl.agents.checkpoint import target_actor_weights
from mmtorchrl.agents.networks import with_step_init
from mmtorchrl.envs.factory import make_env
from mmtorchrl.envs.rollout import rollout, start_state, steps_for
from mmtorchrl.envs.worlds import (
    check_room,
    min_distance_or_threshold,
    sample_start_goal,
)
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.motors import ACTION_NAMES


class FixedEvalSet:
    """`num_episodes` starts and goals drawn once from `seed` at distance in [min_distance (default:
    the arrival threshold), max_distance], and an eval env (same physics, its own generator reseeded
    before every evaluation, so each evaluation sees the same Brownian noise). Timed arrival also
    reports `window_rate`: the fraction arriving within [T_c, T_c + window] (the protocol's in_window)."""

    def __init__(self, make_env, num_episodes: int, max_distance: float, seed: int = 12345,
                 max_steps: int | None = None, min_distance: float | None = None, window: float = 1.0):
        self.env = make_env(num_envs=int(num_episodes), seed=seed)
        self.seed = seed
        self.window = float(window)
        gen = torch.Generator(device=self.env.device).manual_seed(seed)
        lo = min_distance_or_threshold("train.eval.min_distance", min_distance, self.env.task.threshold)
        check_room(self.env.prepared_map, lo, "train.eval.min_distance")
        self.pose, self.goal = sample_start_goal(int(num_episodes), self.env.prepared_map, float(max_distance),
                                                 lo, gen, self.env.device)
        self.max_steps = int(max_steps or self.env.max_steps or 100)

    @torch.no_grad()
    def run(self, policy) -> dict:
        env = self.env
        env.set_seed(self.seed)
        n = env.num_envs
        td = env.reset(TensorDict(pose=self.pose.clone(), desired_goal=self.goal.clone(), batch_size=[n],
                                  device=env.device), set_state=True)
        finished = torch.zeros(n, dtype=torch.bool, device=env.device)
        success = torch.zeros(n, dtype=torch.bool, device=env.device)
        arrival = torch.full((n,), float("nan"), device=env.device)
        ret = torch.zeros(n, device=env.device)
        terminates = env.task.terminates_on_arrival
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for t in range(self.max_steps):
                td = env.step(policy(td))
                r = td.get(("next", "reward")).reshape(n)
                ret += torch.where(finished, 0.0, r)
                if terminates:
                    term = td.get(("next", "terminated")).reshape(n) & ~finished
                    success |= term & (r > 0)
                    arrival = torch.where(term & (r > 0), (t + 1) * env.params.t_c, arrival)
                    finished |= term
                    if bool(finished.all()):
                        break
                else:
                    arrived = (r > 0) & torch.isnan(arrival)
                    arrival = torch.where(arrived, (t + 1) * env.params.t_c, arrival)
                td = step_mdp(td)
        if not terminates:
            success = r > 0  # localization: within the threshold at the last step
        dist = (td.get("pose")[:, :2] - self.goal).norm(dim=-1)
        out = {"success_rate": int(success.sum()) / success.numel(), "return": ret.mean().item(),  # exact k / n
               "final_distance": dist.mean().item()}
        ok = ~torch.isnan(arrival)
        out["mean_arrival_time"] = arrival[ok].mean().item() if ok.any() else float("nan")
        if env.task.name == "timed_arrival":  # arrival (success) is at t >= T_c; NaN (never) compares False
            T_c = env.task.T_c
            out["window_rate"] = int((arrival <= T_c + self.window + 1e-6).sum()) / n
        return out


class TransportProbe:
    """A quick estimate of free-space transport (Fig. 4b's protocol, smaller): `runs` motors from
    (0, 0, 0) towards (1000, 0) for `duration` tau, their mean displacement along x / (duration v_max),
    with the same noise at every evaluation (`seed`). Reported as eval/transport; not used by best.pt."""

    def __init__(self, make_env, seed: int, runs: int = 32, duration: float = 20.0):
        self.env = make_env(num_envs=int(runs), seed=seed)
        self.seed, self.steps = seed, steps_for(duration)
        self.duration = self.steps * self.env.params.t_c

    @torch.no_grad()
    def run(self, policy) -> float:
        env = self.env
        env.set_seed(self.seed)
        td = start_state(env, torch.zeros(3), torch.tensor([[1000.0, 0.0]], device=env.device))
        r = rollout(env, policy, td, self.steps, record_every=None, progress=False)
        return r["td"].get("pose")[:, 0].mean().item() / (self.duration * env.params.v_max)


def arrival(ev: dict) -> float:
    """An evaluation's mean arrival time, inf when nothing arrived (NaN)."""
    a = ev["mean_arrival_time"]
    return a if a == a else float("inf")


class ModelSelection:
    """best.pt: each evaluation on the fixed set (`evaluate`) is compared with the best so far
    (`is_better`, by `beats`), which the five best_* trackers hold (saved in every checkpoint). With
    `target_actor` (train.eval.target_actor) the loss's target actor is evaluated too, in a copy of the
    actor module, and the better of the two actors is the evaluation's."""

    STATE = {"best_success": -1.0,  # success rate of the best evaluation (-1: none yet)
             "best_arrival": float("inf"),  # its mean arrival time (breaks success ties)
             "best_return": -float("inf"),  # its mean return (localization's criterion)
             "best_actor": "online",  # which actor gave it (train.eval.target_actor)
             "best_window": -1.0}  # its window rate (train.eval.criterion=window)

    def __init__(self, eval_set: FixedEvalSet | None, actor=None, criterion: str = "success",
                 terminates_on_arrival: bool = True, target_actor: bool = False, probe: TransportProbe | None = None):
        self.eval_set, self.criterion, self.terminates = eval_set, criterion, terminates_on_arrival
        self.probe = probe  # eval/transport beside each evaluation (free space)
        self.target_actor = copy.deepcopy(actor) if eval_set is not None and target_actor else None
        self.load_state_dict({})

    def state_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.STATE}

    def load_state_dict(self, state: dict):
        for k, default in self.STATE.items():
            setattr(self, k, state.get(k, default))

    def beats(self, ev: dict, ref: dict) -> bool:
        """Evaluation `ev` beats `ref` if it succeeds more often, or as often and arrives sooner on
        average (success saturates early in free space; arrival time keeps improving).
        Localization (no termination) compares the return instead: steps spent within the
        threshold, which rewards both a fast arrival and staying. train.eval.criterion=window (timed
        arrival) compares the fraction arriving within [T_c, T_c + train.eval.window] first."""
        if not self.terminates:
            return ev["return"] > ref["return"]
        if self.criterion == "window" and ev["window_rate"] != ref["window_rate"]:
            return ev["window_rate"] > ref["window_rate"]
        if ev["success_rate"] != ref["success_rate"]:
            return ev["success_rate"] > ref["success_rate"]
        return arrival(ev) < arrival(ref)

    def is_better(self, ev: dict) -> bool:
        """Whether evaluation `ev` beats the best so far (`beats`), i.e. replaces best.pt."""
        return self.beats(ev, {"success_rate": self.best_success, "return": self.best_return,
                               "mean_arrival_time": self.best_arrival, "window_rate": self.best_window})

    def evaluate(self, actor, loss_module) -> tuple[dict, bool]:
        """Evaluate `actor` (and the loss's target actor) on the fixed set: (the scalars, eval/... and
        eval_target/..., whether it is the best evaluation so far, which the trackers then hold:
        the caller writes best.pt)."""
        policy = with_step_init(actor)  # a recurrent actor starts each episode from a zero state
        ev = self.eval_set.run(policy)
        rec = {f"eval/{k}": v for k, v in ev.items()}
        if self.probe is not None:
            rec["eval/transport"] = self.probe.run(policy)
        which = "online"
        if self.target_actor is not None:  # the Polyak average: best.pt may come from it
            self.target_actor.module.load_state_dict(target_actor_weights(loss_module.state_dict()))
            target = with_step_init(self.target_actor)
            ev_target = self.eval_set.run(target)
            rec.update({f"eval_target/{k}": v for k, v in ev_target.items()})
            if self.probe is not None:
                rec["eval_target/transport"] = self.probe.run(target)
            if self.beats(ev_target, ev):
                ev, which = ev_target, "target"
        better = self.is_better(ev)  # higher success; at equal success, faster arrival
        if better:
            self.load_state_dict({"best_success": ev["success_rate"], "best_return": ev["return"],
                                  "best_arrival": arrival(ev), "best_actor": which,
                                  "best_window": ev.get("window_rate", -1.0)})
        return rec, better


def make_selection(cfg, env, actor, final_distance: float) -> ModelSelection:
    """train.eval's evaluation set (none with num_episodes 0; goals up to max_distance, default the
    curriculum's `final_distance`) and best.pt's rule."""
    e = cfg.train.eval
    criterion = str(e.get("criterion", "success"))
    if criterion == "window" and env.task.name != "timed_arrival":
        raise ConfigError(f"train.eval.criterion: 'window' needs task=timed_arrival, got task={env.task.name}; "
                          f"allowed here: success")
    eval_min = min_distance_or_threshold("train.eval.min_distance", e.get("min_distance"), env.task.threshold)
    eval_set = None
    eval_env = lambda **kw: make_env(cfg, **kw)  # noqa: E731
    maps_seed = e.get("maps_seed")
    if maps_seed is not None:  # generated maps: the evaluation set's maps are maps_seed .. maps_seed + world.maps - 1
        if env.world != "random":
            raise ConfigError(f"train.eval.maps_seed: sets the evaluation's generated maps, for world=random; got "
                              f"world={env.world}; allowed there: null")
        options = dict(env.world_options, seed=int(maps_seed))
        eval_env = lambda **kw: make_env(cfg, world_options=options, **kw)  # noqa: E731
    if int(e.num_episodes) > 0:
        eval_set = FixedEvalSet(eval_env, int(e.num_episodes),
                                float(e.max_distance) if e.max_distance else final_distance, seed=int(e.seed),
                                min_distance=eval_min, window=float(e.get("window", 1.0)))
    probe = None
    runs = int(e.get("transport_runs", 0) or 0)
    if runs and eval_set is not None and env.world == "free_space" and env.task.name in ("navigation", "localization"):
        probe = TransportProbe(lambda **kw: make_env(cfg, **kw), seed=int(e.seed) + 1, runs=runs)
    return ModelSelection(eval_set, actor, criterion, env.task.terminates_on_arrival, bool(e.get("target_actor")),
                          probe)


@torch.no_grad()
def policy_map(actor, net, device="cpu", extent: float = 20.0, points: int = 41):
    """Actions of a motor at (0, 0), theta = 0 for targets on a grid (forward, left) in [-extent, extent]^2;
    free-space sensor (zeros); a recurrent actor's first step of an episode. Returns (grid coords
    (points,), actions (points, points, action_dim))."""
    xs = torch.linspace(-extent, extent, points, device=device)
    fwd, left = torch.meshgrid(xs, xs, indexing="ij")
    target = torch.stack([fwd, left], -1).reshape(-1, 2)
    m = target.shape[0]
    td = TensorDict(target=target, sensor=torch.zeros(m, 1, net.sensor_size, net.sensor_size, dtype=torch.uint8,
                                                      device=device),
                    time=torch.zeros(m, 1, device=device), is_init=torch.ones(m, 1, dtype=torch.bool, device=device),
                    batch_size=[m])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = actor(td).get("action")
    return xs.cpu(), action.reshape(points, points, -1).cpu()


def policy_map_figure(actor, net, device="cpu", title: str | None = None):
    """Matplotlib figure of `policy_map`: one panel per action dimension (w', v')."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, act = policy_map(actor, net, device)
    names = ACTION_NAMES[net.motor]
    ranges = {"w'": (-1, 1), "v'": (0, 1)}
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.6), squeeze=False)
    ext = [xs[0].item(), xs[-1].item(), xs[0].item(), xs[-1].item()]
    for ax, (i, name) in zip(axes[0], enumerate(names)):
        # rows = left (y up), columns = forward (x right): the motor points right
        im = ax.imshow(act[:, :, i].T, origin="lower", extent=ext, cmap="coolwarm" if name == "w'" else "viridis",
                       vmin=ranges[name][0], vmax=ranges[name][1])
        ax.plot([0], [0], "k>", ms=8)
        ax.set_xlabel("target forward / a")
        ax.set_ylabel("target left / a")
        ax.set_title(name)
        fig.colorbar(im, ax=ax)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
