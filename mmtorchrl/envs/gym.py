"""Gymnasium front end to MotorEnv: a goal-conditioned single env and a batched vector env.

Both are thin views of ONE batched `MotorEnv`: a step calls `MotorEnv.physics_step`, the reward,
termination and local target come from `MotorEnv.goal_outcome` (the same pure function the
TorchRL env and hindsight relabelling use) and new episodes are drawn by `MotorEnv.reset`
(partial `_reset` mask for the motors that finished, `set_state=True` for given states). Nothing
here integrates physics or defines a reward of its own.

Observation (a `Dict`, as goal-conditioned libraries such as SB3's `HerReplayBuffer` expect):
    achieved_goal  (2,)  motor position x, y (global, in a)
    desired_goal   (2,)  target position x, y (global, in a)
    observation    flat float32, per `obs_mode`:
        "heading" (default): (cos theta, sin theta)  -- depends on the motor only, so a
                   relabelled transition (new desired_goal, same observation) stays exact. The
                   paper's local-frame target is `goal_conditioned_target(...)` of the three keys
                   (a policy computes it inside its network; see benchmarks/vs_sb3.py).
        "target":  the local-frame target (forward, left) / target_range, as the paper feeds it.
                   It depends on the goal: a replay buffer that swaps only desired_goal (SB3's
                   HER) leaves it stale, so use this mode without hindsight relabelling.
      then, for the timed-arrival task, elapsed time / T_c (1,);
      then, when the world has obstacles (or include_sensor=True), the W x W sensor crop
      flattened row-major (W*W values in {0, 1}); free space has no sensor input by default
      (the crop is identically zero there).

Info per step: "time" (elapsed tau after the step) and "is_success" (arrival with positive
reward). `compute_reward(achieved_goal, desired_goal, info)` is vectorised over leading
dimensions; the timed task reads "time" from `info` (for SB3 pass `copy_info_dict=True` to
`HerReplayBuffer`). Truncation at max_steps (MotorEnv's own count) gives `truncated=True`;
termination follows the task (localization never terminates).

Importing this module registers ids `mmtorchrl/<Motor>-<World>-v0` (navigation) and
`mmtorchrl/<Motor>-<World>-<Task>-v0` for the other tasks, with Motor in FullControl, Rotor,
Translator, World in FreeSpace, SquareChannel, CrossChannel, Task in Localization, TimedArrival;
each also has a vector entry point for `gymnasium.make_vec(id, num_envs=N)`.
"""
from __future__ import annotations

import inspect

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from tensordict import TensorDict

from mmtorchrl.config_rules import check_value
from mmtorchrl.envs.motor_env import MotorEnv
from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.physics.motors import ACTION_HIGH, ACTION_LOW, ACTION_NAMES, DEFAULT_R
from mmtorchrl.physics.sensor import local_target

OBS_MODES = ("heading", "target")
POSITION_BOUND = 1e6  # declared bound of achieved/desired goal coordinates (in a)


def goal_conditioned_target(observation, achieved_goal, desired_goal, target_range: float = 30.0):
    """Local-frame target (forward, left) / target_range from a "heading"-mode observation.

    Works on torch tensors with leading batch dims (inside a policy network) and is exact for
    relabelled goals, because it is recomputed from the stored position and heading.
    """
    theta = torch.atan2(observation[..., 1], observation[..., 0])
    pose = torch.cat([achieved_goal, theta.unsqueeze(-1)], dim=-1)
    return local_target(pose, desired_goal, target_range) / target_range


def goal_observation(env: MotorEnv, pose, desired_goal, time, obs_mode: str = "heading",
                     include_sensor: bool | None = None) -> dict[str, torch.Tensor]:
    """The wrapper's Dict observation as tensors on the env's device, from MotorEnv state
    (pose (n, 3), desired_goal (n, 2), time (n, 1)); e.g. to run a gymnasium-trained policy
    inside MotorEnv's own loops (benchmarks/vs_sb3.py evaluates SB3 on MotorEnv this way)."""
    if include_sensor is None:
        include_sensor = env.obstacle_map is not None
    parts = []
    if obs_mode == "heading":
        parts.append(torch.stack([torch.cos(pose[:, 2]), torch.sin(pose[:, 2])], -1))
    else:
        _, _, target = env.goal_outcome(pose, desired_goal, time)
        parts.append(target / env.task.target_range)
    if env.task.name == "timed_arrival":
        parts.append(time / max(env.task.T_c, env.params.t_c))
    if include_sensor:
        parts.append(env.observe(pose).reshape(pose.shape[0], -1).to(pose.dtype))
    return dict(observation=torch.cat(parts, -1), achieved_goal=pose[:, :2], desired_goal=desired_goal)


class _MotorCore:
    """State (pose, goal, step count) of N motors and the numpy views both envs return."""

    def __init__(self, num_envs: int, obs_mode: str, include_sensor: bool | None, env_kwargs: dict,
                 env: MotorEnv | None = None):
        check_value("include_sensor", include_sensor, "bool|null")  # "no" would be a true string
        if not isinstance(obs_mode, str) or obs_mode not in OBS_MODES:
            raise ConfigError(f"obs_mode: unknown observation mode {shown(obs_mode)}; allowed: {', '.join(OBS_MODES)}")
        if env is not None and (env_kwargs or env.num_envs != num_envs):
            raise ConfigError(f"env: a given MotorEnv must have num_envs={num_envs} and no further env keywords")
        allowed = [k for k in inspect.signature(MotorEnv.__init__).parameters if k not in ("self", "num_envs")]
        unknown = sorted(set(env_kwargs) - set(allowed))
        if unknown:
            hint = (" (a single env has one motor; N motors: gymnasium.make_vec(id, num_envs=N, "
                    "vectorization_mode='vector_entry_point'))") if unknown == ["num_envs"] else ""
            raise ConfigError(f"env keywords: unknown {unknown}{hint}; allowed: obs_mode, include_sensor, "
                              f"{', '.join(allowed)}")
        self.env = MotorEnv(num_envs=num_envs, **env_kwargs) if env is None else env
        self.n = num_envs
        self.obs_mode = obs_mode
        self.include_sensor = (self.env.obstacle_map is not None) if include_sensor is None else bool(include_sensor)
        self.timed = self.env.task.name == "timed_arrival"
        dev = self.env.device
        self.pose = torch.zeros(self.n, 3, device=dev)
        self.goal = torch.zeros(self.n, 2, device=dev)
        self.steps = torch.zeros(self.n, 1, dtype=torch.int64, device=dev)
        self._last_success = torch.zeros(self.n, 1, dtype=torch.bool, device=dev)
        W = self.env.sensor_size
        # finite declared bounds (positions: far beyond any reachable distance; time: episode end)
        t_end = (self.env.max_steps or 10**7) * self.env.params.t_c / max(self.env.task.T_c, self.env.params.t_c)
        low = [-1.0, -1.0] + [0.0] * int(self.timed) + [0.0] * (W * W if self.include_sensor else 0)
        high = [1.0, 1.0] + [t_end] * int(self.timed) + [1.0] * (W * W if self.include_sensor else 0)
        self.obs_dim = len(low)
        goal_box = lambda: spaces.Box(-POSITION_BOUND, POSITION_BOUND, (2,), np.float32)  # noqa: E731
        self.single_observation_space = spaces.Dict(
            observation=spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32),
            achieved_goal=goal_box(),
            desired_goal=goal_box(),
        )
        motor = self.env.motor
        self.single_action_space = spaces.Box(np.array(ACTION_LOW[motor], np.float32),
                                              np.array(ACTION_HIGH[motor], np.float32), dtype=np.float32)

    # ---- episodes ------------------------------------------------------------------------------
    def reset(self, mask: torch.Tensor | None = None, seed: int | None = None, options: dict | None = None):
        """New episodes for the motors in `mask` (all when None), drawn by MotorEnv.reset, or
        set to options["pose"] (n, 3) / options["desired_goal"] (n, 2) when given."""
        env = self.env
        if seed is not None:
            env.set_seed(int(seed))
        options = options or {}
        unknown = sorted(set(options) - {"pose", "desired_goal"})
        if unknown:
            raise ConfigError(f"reset options: unknown {unknown}; allowed: pose, desired_goal")
        given = {k: options[k] for k in ("pose", "desired_goal") if options.get(k) is not None}
        if given:
            if mask is not None:
                raise ConfigError("reset options: pose/desired_goal set every motor; no partial reset with them")
            state = {}
            for k, v in given.items():
                width = 3 if k == "pose" else 2
                t = torch.as_tensor(np.asarray(v, np.float32), device=env.device)
                if t.numel() != self.n * width:
                    raise ConfigError(f"reset options: {k} must hold {width} values per motor (x, y{', theta' if width == 3 else ''}) "
                                      f"for {self.n} motor(s), got shape {tuple(t.shape)}")
                state[k] = t.reshape(self.n, width)
            state = TensorDict(state, batch_size=[self.n], device=env.device)
            td = env.reset(state, set_state=True)
        elif mask is None:
            td = env.reset()
        else:
            td = env.reset(TensorDict(_reset=mask.reshape(self.n, 1), batch_size=[self.n], device=env.device))
        if mask is None:
            self.pose, self.goal = td.get("pose").clone(), td.get("desired_goal").clone()
            self.steps = torch.zeros_like(self.steps)
            self._last_success = torch.zeros_like(self._last_success)
        else:
            m = mask.reshape(self.n, 1)
            self.pose = torch.where(m, td.get("pose"), self.pose)
            self.goal = torch.where(m, td.get("desired_goal"), self.goal)
            self.steps = torch.where(m, torch.zeros_like(self.steps), self.steps)
            self._last_success = self._last_success & ~m

    def step(self, action):
        """Advance every motor one control step; returns (reward, terminated, truncated), each (n, 1)."""
        env = self.env
        a = torch.as_tensor(np.asarray(action, np.float32), device=env.device)
        if a.numel() != self.n * env.action_dim:
            raise ConfigError(f"action: motor {env.motor!r} takes {env.action_dim} value(s) per motor "
                              f"({', '.join(ACTION_NAMES[env.motor])}) for {self.n} motor(s), got shape {tuple(a.shape)}")
        a = a.reshape(self.n, env.action_dim)
        if not torch.isfinite(a).all():
            raise ConfigError("action: contains NaN or inf")
        self.pose = env.physics_step(self.pose, a)
        self.steps = self.steps + 1
        reward, terminated, _ = env.goal_outcome(self.pose, self.goal, self.time())
        truncated = torch.zeros_like(terminated) if env.max_steps is None else (self.steps >= env.max_steps) & ~terminated
        self._last_success = terminated & (reward > 0)
        return reward, terminated, truncated

    def time(self) -> torch.Tensor:
        return self.steps.to(self.pose.dtype) * self.env.params.t_c

    # ---- views ---------------------------------------------------------------------------------
    def observation(self) -> dict[str, np.ndarray]:
        obs = goal_observation(self.env, self.pose, self.goal, self.time(), self.obs_mode, self.include_sensor)
        return {k: _np(v) for k, v in obs.items()}

    def info(self) -> dict[str, np.ndarray]:
        success = self._last_success
        return dict(time=_np(self.time()).reshape(self.n).astype(np.float64), is_success=_np(success).reshape(self.n))

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Reward of MotorEnv.goal_outcome for goals (..., 2); `info` may be a dict, a sequence
        of dicts (one per row, as SB3 passes them) or None (untimed tasks only)."""
        env = self.env
        ag = torch.as_tensor(np.asarray(achieved_goal, np.float32), device=env.device)
        dg = torch.as_tensor(np.asarray(desired_goal, np.float32), device=env.device)
        if ag.shape[-1:] != (2,) or dg.shape[-1:] != (2,):
            raise ConfigError(f"compute_reward: goals are (..., 2) positions, got achieved_goal {tuple(ag.shape)} "
                              f"and desired_goal {tuple(dg.shape)}")
        try:
            batch = torch.broadcast_shapes(ag.shape[:-1], dg.shape[:-1])
        except RuntimeError:
            raise ConfigError(f"compute_reward: achieved_goal {tuple(ag.shape)} and desired_goal {tuple(dg.shape)} "
                              f"do not broadcast") from None
        if self.timed:
            time = torch.as_tensor(_info_times(info, batch), dtype=torch.float32, device=env.device)
            time = time.reshape(batch + (1,))
        else:
            time = torch.zeros(batch + (1,), device=env.device)
        # The reward depends on the position only: heading 0 stands in for the unknown one.
        pose = torch.cat([ag.expand(batch + (2,)), torch.zeros(batch + (1,), device=env.device)], -1)
        reward, _, _ = env.goal_outcome(pose, dg.expand(batch + (2,)), time)
        return _np(reward[..., 0]).astype(np.float32)


def _np(t: torch.Tensor) -> np.ndarray:
    """Host copy at the gymnasium boundary (floats as float32)."""
    a = t.detach().to("cpu").numpy()  # shares memory with a CPU tensor: copy, never hand out state
    return a.astype(np.float32) if t.is_floating_point() else a.copy()


def _info_times(info, batch) -> np.ndarray:
    msg = ("compute_reward: the timed_arrival reward needs the elapsed time in info['time'] "
           "(with SB3's HerReplayBuffer pass copy_info_dict=True)")
    if isinstance(info, dict):
        if "time" not in info:
            raise ConfigError(msg)
        return np.broadcast_to(np.asarray(info["time"], np.float32), batch).copy()
    if info is None:
        raise ConfigError(msg)
    items = list(np.asarray(info, dtype=object).reshape(-1))
    if not items or any(not isinstance(i, dict) or "time" not in i for i in items):
        raise ConfigError(msg)
    return np.asarray([float(i["time"]) for i in items], np.float32).reshape(batch)


class MotorGymEnv(gymnasium.Env):
    """One motor as a goal-conditioned `gymnasium.Env` (module docstring: spaces, info, reward).

    Keyword arguments other than obs_mode / include_sensor go to MotorEnv (motor, R, world, task,
    lam, brownian, max_steps, device, seed, max_target_distance, ...). `reset(options=...)`
    accepts "pose" (3,) and "desired_goal" (2,) for a given start state (fixed evaluation sets).
    """

    metadata = {"render_modes": []}

    def __init__(self, obs_mode: str = "heading", include_sensor: bool | None = None, env: MotorEnv | None = None,
                 **env_kwargs):
        self._core = _MotorCore(1, obs_mode, include_sensor, env_kwargs, env)
        self.observation_space = self._core.single_observation_space
        self.action_space = self._core.single_action_space

    @property
    def motor_env(self) -> MotorEnv:
        """The underlying TorchRL env (e.g. to set max_target_distance for a curriculum)."""
        return self._core.env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._core.reset(seed=seed, options=options)
        return self._obs(), self._info()

    def step(self, action):
        reward, terminated, truncated = self._core.step(action)
        return (self._obs(), float(reward[0, 0]), bool(terminated[0, 0]), bool(truncated[0, 0]), self._info())

    def compute_reward(self, achieved_goal, desired_goal, info):
        return self._core.compute_reward(achieved_goal, desired_goal, info)

    def _obs(self):
        return {k: v[0] for k, v in self._core.observation().items()}

    def _info(self):
        info = self._core.info()
        return dict(time=float(info["time"][0]), is_success=bool(info["is_success"][0]))


class MotorVectorEnv(VectorEnv):
    """N motors as one `gymnasium.vector.VectorEnv` over a single batched MotorEnv.

    autoreset_mode: NEXT_STEP (gymnasium's default: the step after an episode ends resets that
    motor and ignores its action) or SAME_STEP (finished motors are reset inside the same step;
    their last observation is in info["final_obs"], masked by info["_final_obs"]).
    """

    def __init__(self, num_envs: int = 64, obs_mode: str = "heading", include_sensor: bool | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, env: MotorEnv | None = None,
                 **env_kwargs):
        self._core = _MotorCore(num_envs if env is None else env.num_envs, obs_mode, include_sensor, env_kwargs, env)
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        if autoreset_mode not in modes and autoreset_mode not in [m.value for m in modes]:
            raise ConfigError(f"autoreset_mode: unknown {shown(autoreset_mode)}; allowed: "
                              f"{', '.join(m.value for m in modes)} (or gymnasium.vector.AutoresetMode's)")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.num_envs = num_envs = self._core.n
        self.metadata = {"render_modes": [], "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = self._core.single_observation_space
        self.single_action_space = self._core.single_action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._needs_reset = torch.zeros(num_envs, dtype=torch.bool, device=self._core.env.device)

    @property
    def motor_env(self) -> MotorEnv:
        return self._core.env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._core.reset(seed=seed, options=options)
        self._needs_reset.zero_()
        if seed is not None:
            self.action_space.seed(seed)
        return self._core.observation(), self._vinfo(self._core.info())

    def step(self, actions):
        core = self._core
        # One host sync per step for the autoreset branch; the gymnasium API is on the host anyway.
        restart = self._needs_reset if bool(self._needs_reset.any()) else None
        if restart is not None:
            # next-step autoreset: these motors start a new episode and their action is ignored
            core.reset(mask=restart)
            reset_pose = core.pose
        reward, terminated, truncated = core.step(actions)
        reward, terminated, truncated = reward.reshape(-1), terminated.reshape(-1), truncated.reshape(-1)
        if restart is not None:
            m = restart.reshape(-1, 1)
            core.pose = torch.where(m, reset_pose, core.pose)
            core.steps = torch.where(m, torch.zeros_like(core.steps), core.steps)
            core._last_success = core._last_success & ~m
            reward = torch.where(restart, torch.zeros_like(reward), reward)
            terminated, truncated = terminated & ~restart, truncated & ~restart
        done = terminated | truncated
        info = self._vinfo(core.info())
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if bool(done.any()):
                info["final_obs"] = core.observation()
                info["final_info"] = info.copy()
                info["_final_obs"] = info["_final_info"] = _np(done)
                core.reset(mask=done)
                info.update(self._vinfo(core.info()))
        else:
            self._needs_reset = done.clone()
        return core.observation(), _np(reward), _np(terminated), _np(truncated), info

    def compute_reward(self, achieved_goal, desired_goal, info):
        return self._core.compute_reward(achieved_goal, desired_goal, info)

    def _vinfo(self, info: dict) -> dict:
        mask = np.ones(self.num_envs, dtype=bool)
        out = dict(info)
        for k in info:
            out["_" + k] = mask
        return out


def make_gym_env(cfg, obs_mode: str = "heading", include_sensor: bool | None = None, **overrides) -> MotorGymEnv:
    """MotorGymEnv on `mmtorchrl.make_env(cfg, num_envs=1, **overrides)` (the Hydra config's env)."""
    from mmtorchrl.envs.factory import make_env

    return MotorGymEnv(obs_mode, include_sensor, env=make_env(cfg, **{**overrides, "num_envs": 1}))


def make_vector_env(cfg, num_envs: int | None = None, obs_mode: str = "heading", include_sensor: bool | None = None,
                    autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **overrides) -> MotorVectorEnv:
    """MotorVectorEnv on one `mmtorchrl.make_env(cfg, ...)` (num_envs defaults to cfg.env.num_envs)."""
    from mmtorchrl.envs.factory import make_env

    if num_envs is not None:
        overrides["num_envs"] = num_envs
    return MotorVectorEnv(obs_mode=obs_mode, include_sensor=include_sensor, autoreset_mode=autoreset_mode,
                          env=make_env(cfg, **overrides))


# ---- registration ---------------------------------------------------------------------------
_MOTORS = {"FullControl": "full_control", "Rotor": "rotor", "Translator": "translator"}
_WORLDS = {"FreeSpace": "free_space", "SquareChannel": "square_channel", "CrossChannel": "cross_channel"}
_TASKS = {"": "navigation", "-Localization": "localization", "-TimedArrival": "timed_arrival"}


def _pinned(env_id: str, kwargs: dict) -> dict:
    """The id's motor, world and task stay as its name says: another value passed as a keyword is a
    one-line error (gymnasium would let it replace the registered one silently)."""
    m_name, rest = env_id.split("/", 1)[1].rsplit("-v", 1)[0].split("-", 1)
    w_name, _, t_name = rest.partition("-")
    fixed = dict(motor=_MOTORS[m_name], world=_WORLDS[w_name], task=_TASKS["-" + t_name if t_name else ""])
    for key, value in fixed.items():
        if kwargs.get(key, value) != value:
            raise ConfigError(f"{key}: the id {shown(env_id)} is {key}={shown(value)}, got {key}={shown(kwargs[key])}; use the id "
                              f"of that {key} (mmtorchrl.envs.gym.ENV_IDS lists them)")
    return {**kwargs, **fixed}


def _single_entry_point(_id: str, **kwargs):
    return MotorGymEnv(**_pinned(_id, kwargs))


def _vector_entry_point(num_envs: int = 64, _id: str | None = None, **kwargs):
    return MotorVectorEnv(num_envs=num_envs, **(_pinned(_id, kwargs) if _id else kwargs))


def register_envs() -> list[str]:
    """Register every motor x world x task id (idempotent); returns the ids."""
    ids = []
    for m_name, motor in _MOTORS.items():
        for w_name, world in _WORLDS.items():
            for t_name, task in _TASKS.items():
                env_id = f"mmtorchrl/{m_name}-{w_name}{t_name}-v0"
                ids.append(env_id)
                if env_id in gymnasium.registry:
                    continue
                gymnasium.register(
                    id=env_id,
                    entry_point="mmtorchrl.envs.gym:_single_entry_point",
                    vector_entry_point="mmtorchrl.envs.gym:_vector_entry_point",
                    kwargs=dict(motor=motor, R=DEFAULT_R[motor], world=world, task=task, _id=env_id),
                    disable_env_checker=False,
                )
    return ids


ENV_IDS = register_envs()

__all__ = ["MotorGymEnv", "MotorVectorEnv", "make_gym_env", "make_vector_env", "goal_conditioned_target",
           "goal_observation", "ENV_IDS", "register_envs", "OBS_MODES"]
