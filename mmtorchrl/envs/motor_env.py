"""MotorEnv: a batch of Brownian micro/nano motors as one TorchRL environment.

The class only declares specs and calls the pure kernels of `mmtorchrl.physics` and
`mmtorchrl.envs.tasks`. The state lives in the tensordict (pose, desired_goal, step_count), so a
step is a pure function of its input and any transition can be replayed or relabelled.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from mmtorchrl.config_rules import check_device, check_value
from mmtorchrl.envs.tasks import TaskSpec, goal_outcome
from mmtorchrl.envs.worlds import (
    check_room,
    make_obstacle_map,
    min_distance_or_threshold,
    sample_start_goal,
    world_size,
)
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.integrators import free_space_step
from mmtorchrl.physics.maps import MapStack, ObstacleMap
from mmtorchrl.physics.motors import (
    ACTION_DIMS,
    ACTION_HIGH,
    ACTION_LOW,
    ACTION_NAMES,
    MotorParams,
    action_to_controls,
    make_motor_params,
)
from mmtorchrl.physics.obstacles import channel_step
from mmtorchrl.physics.sensor import sensor_crop

DEFAULT_MAX_STEPS = {"full_control": 100, "rotor": 100, "translator": 500}
_UNSET = object()


class MotorEnv(EnvBase):
    """N motors stepping together. Keys (batch [num_envs]):

    pose (3: x, y, theta), achieved_goal (2, = pose xy), desired_goal (2, global target xy),
    target (2, target in the motor frame (forward, left), projected onto 30a), sensor
    (1, W, W uint8 oriented crop, zeros in free space), time (1, elapsed tau), step_count (1).
    Action: (num_envs, action_dim) normalised (docs/PHYSICS.md; full_control (w', v'), rotor (w',),
    translator (v',)). Episodes end on the task's termination or are truncated at max_steps.
    With a MapStack world (world=random, world_options maps = K > 1) motor i lives in map i % K
    (`map_index`): its pose, goal and sensor are in that map's frame.
    """

    _supports_set_state = True

    def __init__(
        self,
        motor: str = "full_control",
        R: float | None = None,
        world: str = "free_space",
        task: str = "navigation",
        num_envs: int = 1,
        lam: float | None = None,
        brownian: bool = True,
        max_steps=_UNSET,
        device="cpu",
        seed: int | None = 0,
        *,
        D_t: float | None = None,
        translational_noise: bool | None = None,
        rotational_noise: bool | None = None,
        periodic: bool = False,
        sensor_size: int = 30,
        threshold: float = 1.0,
        T_c: float = 5.0,
        target_range: float = 30.0,
        max_target_distance: float | None = None,
        min_target_distance: float | None = None,
        backend: str = "auto",
        world_options: dict | None = None,
    ):
        for key, value, rule in (("env.num_envs", num_envs, "int>=1"), ("env.sensor_size", sensor_size, "int>=2"),
                                 ("env.brownian", brownian, "bool"), ("env.translational_noise", translational_noise, "bool|null"),
                                 ("env.rotational_noise", rotational_noise, "bool|null"), ("world.periodic", periodic, "bool"),
                                 ("env.seed", seed, "int>=0|null"), ("env.backend", backend, ("auto", "torch", "numba"))):
            check_value(key, value, rule)
        num_envs, sensor_size = int(num_envs), int(sensor_size)  # 4.0 from a config is a whole float
        device = check_device("env.device", device)
        self.params: MotorParams = make_motor_params(
            motor, R=R, lam=lam, D_t=D_t, brownian=brownian,
            translational_noise=translational_noise, rotational_noise=rotational_noise,
        )
        self.task = TaskSpec(task, threshold=threshold, T_c=T_c, target_range=target_range)
        if max_steps is _UNSET:
            max_steps = DEFAULT_MAX_STEPS[motor]  # motor: checked by make_motor_params
        check_value("env.max_steps", max_steps, "int>=1|null")  # null: never truncate
        max_steps = None if max_steps is None else int(max_steps)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.motor = motor
        self.world = world
        self.num_envs = num_envs
        self.max_steps = max_steps
        self.sensor_size = sensor_size
        self.backend = backend
        self._omap: ObstacleMap | MapStack | None = make_obstacle_map(world, periodic, sensor_size, device, world_options)
        self.map_index = self._omap.map_of(num_envs, device) if isinstance(self._omap, MapStack) else None
        self.world_options = dict(world_options or {})
        self.periodic = periodic
        self.world_size = world_size(self._omap)
        self.max_target_distance = self.world_size if max_target_distance is None else max_target_distance
        self.min_target_distance = min_target_distance
        self._make_specs()
        self.rng = torch.Generator(device=device)
        self.set_seed(0 if seed is None else seed)

    # ---- public helpers --------------------------------------------------------------------
    @property
    def obstacle_map(self) -> torch.Tensor | None:
        """(H, W) uint8 map (1 = obstacle), (K, H, W) for a MapStack, or None in free space."""
        return None if self._omap is None else self._omap.grid

    @property
    def prepared_map(self) -> ObstacleMap | MapStack | None:
        return self._omap

    @property
    def action_dim(self) -> int:
        return ACTION_DIMS[self.motor]

    @property
    def max_target_distance(self) -> float:
        """Largest start-target distance drawn at reset (the curriculum drives it)."""
        return self._max_target_distance

    @max_target_distance.setter
    def max_target_distance(self, value: float):
        check_value("max_target_distance", value, ">0")
        self._max_target_distance = float(value)

    @property
    def min_target_distance(self) -> float:
        """Smallest start-target distance drawn at reset (default: the arrival threshold). Raising it
        makes chance arrivals rare: the setting where hindsight relabelling matters."""
        return self._min_target_distance

    @min_target_distance.setter
    def min_target_distance(self, value: float | None):
        value = min_distance_or_threshold("env.min_target_distance", value, self.task.threshold)
        check_room(self._omap, value, "env.min_target_distance")
        self._min_target_distance = value

    @property
    def meta(self) -> dict:
        meta = dict(motor=self.motor, R=self.params.R, world=self.world, task=self.task.name,
                    W=self.sensor_size, lam=self.params.lam, periodic=self.periodic)
        if self.world_options:
            meta["world_options"] = dict(self.world_options)
        return meta

    def goal_outcome(self, pose, desired_goal, time):
        """The env's pure reward/termination/local-target function (see tasks.goal_outcome)."""
        return goal_outcome(pose, desired_goal, time, self.task)

    def observe(self, pose: torch.Tensor) -> torch.Tensor:
        """Sensor crop (N, 1, W, W) uint8 for poses (N, 3)."""
        if self._omap is None:
            return torch.zeros(pose.shape[0], 1, self.sensor_size, self.sensor_size, dtype=torch.uint8,
                               device=pose.device)
        return sensor_crop(self._omap, pose, self.sensor_size, backend=self.backend, index=self.map_index)

    def physics_step(self, pose: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        w, v = action_to_controls(self.motor, action, self.params.v_max, self.params.w_max)
        if self._omap is None:
            return free_space_step(pose, w, v, self.params, generator=self.rng)
        return channel_step(pose, w, v, self.params, self._omap, generator=self.rng, backend=self.backend,
                            index=self.map_index)

    # ---- EnvBase ---------------------------------------------------------------------------
    def _make_specs(self):
        n, W, dev = self.num_envs, self.sensor_size, self.device
        shape = (n,)
        self.observation_spec = Composite(
            pose=Unbounded(shape=(n, 3), device=dev),
            achieved_goal=Unbounded(shape=(n, 2), device=dev),
            desired_goal=Unbounded(shape=(n, 2), device=dev),
            target=Unbounded(shape=(n, 2), device=dev),
            sensor=Bounded(0, 1, shape=(n, 1, W, W), dtype=torch.uint8, device=dev),
            time=Unbounded(shape=(n, 1), device=dev),
            step_count=Unbounded(shape=(n, 1), dtype=torch.int64, device=dev),
            shape=shape,
            device=dev,
        )
        low = torch.tensor(ACTION_LOW[self.motor], device=dev).expand(n, -1)
        high = torch.tensor(ACTION_HIGH[self.motor], device=dev).expand(n, -1)
        self.action_spec = Bounded(low=low, high=high, shape=(n, self.action_dim), device=dev)
        self.reward_spec = Unbounded(shape=(n, 1), device=dev)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=shape, device=dev)

    def _set_seed(self, seed: int | None):
        self.rng.manual_seed(int(seed) if seed is not None else 0)

    def _observation(self, pose, goal, step_count):
        time = step_count.to(pose.dtype) * self.params.t_c
        reward, terminated, target = goal_outcome(pose, goal, time, self.task)
        obs = TensorDict(
            pose=pose, achieved_goal=pose[:, :2].clone(), desired_goal=goal, target=target,
            sensor=self.observe(pose), time=time, step_count=step_count,
            batch_size=self.batch_size, device=self.device,
        )
        return obs, reward, terminated

    def _reset(self, tensordict: TensorDictBase | None = None, set_state: bool = False, **kwargs):
        n, dev = self.num_envs, self.device
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n)
        idx = torch.arange(n, device=dev) if mask is None else torch.nonzero(mask).squeeze(-1)
        pose = torch.zeros(n, 3, device=dev)
        goal = torch.zeros(n, 2, device=dev)
        if idx.numel():
            p, g = sample_start_goal(idx.numel(), self._omap, self._max_target_distance, self._min_target_distance,
                                     self.rng, dev, index=None if self.map_index is None else self.map_index[idx])
            pose[idx], goal[idx] = p, g
        if tensordict is not None and (set_state or mask is None):
            # reset(TensorDict(pose=..., desired_goal=...)) starts those episodes (either key optional);
            # a partial reset (a "_reset" mask, the collector's path) draws new ones unless set_state=True
            pose, goal = self._given_state(tensordict, pose, goal)
        obs, _, _ = self._observation(pose, goal, torch.zeros(n, 1, dtype=torch.int64, device=dev))
        false = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        obs.update(dict(done=false, terminated=false.clone(), truncated=false.clone()))
        return obs

    def _given_state(self, td, pose, goal):
        keys = td.keys()
        if "pose" in keys:
            pose = td.get("pose").to(device=self.device, dtype=pose.dtype).reshape(self.num_envs, 3).clone()
            if not torch.isfinite(pose).all():
                raise ConfigError("reset: given pose contains NaN or inf")
            if self._omap is not None:
                from mmtorchrl.physics.obstacles import is_valid_position

                bad = ~is_valid_position(self._omap, pose[:, :2], self.map_index)
                if bad.any():
                    i = int(torch.nonzero(bad)[0])
                    raise ConfigError(f"reset: given pose {pose[i].tolist()} (env {i}) lies inside an obstacle "
                                      "or outside the map; a motor needs 2a clearance from every obstacle pixel")
        if "desired_goal" in keys:
            goal = td.get("desired_goal").to(device=self.device, dtype=goal.dtype).reshape(self.num_envs, 2).clone()
        return pose, goal

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        pose = tensordict.get("pose")
        action = tensordict.get("action")
        if action.shape[-1:] != (self.action_dim,):  # e.g. a rotor's policy (w',) on a full-control env
            raise ConfigError(f"action: motor {self.motor!r} takes actions of size {self.action_dim} "
                              f"({', '.join(ACTION_NAMES[self.motor])}), got shape {tuple(action.shape)}")
        if action.device.type == "cpu" and not torch.isfinite(action).all():  # no device sync on GPU
            raise ConfigError("action: contains NaN or inf")
        new_pose = self.physics_step(pose, action)
        step_count = tensordict.get("step_count") + 1
        obs, reward, terminated = self._observation(new_pose, tensordict.get("desired_goal"), step_count)
        if self.max_steps is None:
            truncated = torch.zeros_like(terminated)
        else:
            truncated = (step_count >= self.max_steps) & ~terminated
        obs.update(dict(reward=reward, terminated=terminated, truncated=truncated, done=terminated | truncated))
        return obs
