"""Motor models (the paper's Eqs. 1-3): parameters and the mapping from normalised actions to (w, v).

Units: lengths in particle radius a, time in tau = 1/D_r, energy in kT.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import MOTOR_TYPES

ACTION_DIMS = {"full_control": 2, "rotor": 1, "translator": 1}
ACTION_NAMES = {"full_control": ("w'", "v'"), "rotor": ("w'",), "translator": ("v'",)}  # the components, in order
# Normalised action bounds per motor: full_control (w', v'), rotor (w',), translator (v',).
ACTION_LOW = {"full_control": (-1.0, 0.0), "rotor": (-1.0,), "translator": (0.0,)}
ACTION_HIGH = {"full_control": (1.0, 1.0), "rotor": (1.0,), "translator": (1.0,)}

DEFAULT_D_T = 1.33  # a^2/tau, Stokes-Einstein for a 1 um sphere
# conf/motor/*.yaml's R: what train.py, evaluate.py's baselines and the gym ids use when none is given
# (MotorEnv / make_motor_params with R=None: 1.0 for every motor)
DEFAULT_R = {"full_control": 1.0, "rotor": 3.0, "translator": 1.0}


@dataclass(frozen=True)
class MotorParams:
    """Physical parameters of one motor type, in reduced units (a, tau = 1/D_r, kT; docs/PHYSICS.md)."""

    motor: str = "full_control"
    R: float = 1.0  # turning radius in a; w_max = v_max / R
    v_max: float = 20.0
    D_t: float = DEFAULT_D_T
    D_r: float = 1.0
    kT: float = 1.0
    t_c: float = 0.1
    n_substeps: int = 100
    translational_noise: bool = True
    rotational_noise: bool = True

    @property
    def dt(self) -> float:
        return self.t_c / self.n_substeps

    @property
    def w_max(self) -> float:
        return self.v_max / self.R

    @property
    def step_length(self) -> float:
        """Distance v_max t_c covered in one control step at full speed (noise-free)."""
        return self.v_max * self.t_c

    @property
    def mobility(self) -> float:
        """D_t / kT (Stokes-Einstein): velocity per unit force."""
        return self.D_t / self.kT

    @property
    def lam(self) -> float:
        """Disturbance level lambda = sqrt(D_t t_c) / (v_max t_c)."""
        return lambda_from_diffusivity(self.D_t, self.v_max, self.t_c)

    @property
    def sigma_r(self) -> float:
        """Std of one substep's translational noise per axis (0 when switched off)."""
        return math.sqrt(2.0 * self.D_t * self.dt) if self.translational_noise else 0.0

    @property
    def sigma_theta(self) -> float:
        """Std of one substep's rotational noise (0 when switched off)."""
        return math.sqrt(2.0 * self.D_r * self.dt) if self.rotational_noise else 0.0

    def with_(self, **kw) -> "MotorParams":
        return replace(self, **kw)


def diffusivity_from_lambda(lam: float, v_max: float = 20.0, t_c: float = 0.1) -> float:
    """D_t = lambda^2 v_max^2 t_c (sweeping lambda sets D_t; lambda = sqrt(D_t t_c) / (v_max t_c))."""
    return lam * lam * v_max * v_max * t_c


def lambda_from_diffusivity(D_t: float, v_max: float = 20.0, t_c: float = 0.1) -> float:
    return math.sqrt(D_t * t_c) / (v_max * t_c)


def make_motor_params(
    motor: str,
    R: float | None = None,
    lam: float | None = None,
    D_t: float | None = None,
    brownian: bool = True,
    translational_noise: bool | None = None,
    rotational_noise: bool | None = None,
    **kw,
) -> MotorParams:
    """Validated MotorParams. lam and D_t are alternatives; lam=None and D_t=None mean D_t = 1.33."""
    from mmtorchrl.config_rules import check_value, is_number  # here: config_rules imports this module

    if not isinstance(motor, str) or motor not in MOTOR_TYPES:
        raise ConfigError(f"motor: unknown motor {shown(motor)}; allowed: {', '.join(MOTOR_TYPES)}")
    R = 1.0 if R is None else R
    if not is_number(R) or R <= 0:
        raise ConfigError(f"motor.R: turning radius must be a finite number > 0, got {shown(R)}")
    if lam is not None and D_t is not None:
        raise ConfigError("env.lam / D_t: give at most one of lam and D_t")
    if lam is not None:
        if not is_number(lam) or lam < 0:
            raise ConfigError(f"env.lam: disturbance level must be a finite number >= 0, got {shown(lam)}")
        D_t = diffusivity_from_lambda(float(lam), kw.get("v_max", 20.0), kw.get("t_c", 0.1))
        if not math.isfinite(D_t):
            raise ConfigError(f"env.lam: disturbance level {lam!r} gives an infinite diffusivity; allowed: a finite "
                              f"number >= 0 (the paper's lambdas are below 2)")
    if D_t is None:
        D_t = DEFAULT_D_T
    check_value("D_t", D_t, ">=0")  # the translational diffusivity
    return MotorParams(
        motor=motor,
        R=float(R),
        D_t=float(D_t),
        translational_noise=brownian if translational_noise is None else translational_noise,
        rotational_noise=brownian if rotational_noise is None else rotational_noise,
        **kw,
    )


def mirror_action(motor: str, action):
    """The action of the motor's mirror image (reflected about its own axis): w' negated
    (full-control, rotor); a translator's v' is unchanged."""
    if motor == "full_control":
        return action * action.new_tensor([-1.0, 1.0])
    return -action if motor == "rotor" else action


def action_to_controls(motor: str, action: torch.Tensor, v_max: float, w_max: float):
    """Normalised action (N, action_dim) -> angular speed w (N,) and propulsion speed v (N,).

    Actions outside the spec are clipped, so a noisy exploration action cannot exceed v_max/w_max.
    """
    if motor == "full_control":
        w = action[..., 0].clamp(-1.0, 1.0) * w_max
        v = action[..., 1].clamp(0.0, 1.0) * v_max
    elif motor == "rotor":
        w = action[..., 0].clamp(-1.0, 1.0) * w_max
        v = torch.full_like(w, v_max)
    elif motor == "translator":
        v = action[..., 0].clamp(0.0, 1.0) * v_max
        w = torch.zeros_like(v)
    else:  # pragma: no cover - validated upstream
        raise ConfigError(f"motor: unknown motor {motor!r}; allowed: {', '.join(MOTOR_TYPES)}")
    return w, v
