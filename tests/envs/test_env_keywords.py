"""The keywords of MotorEnv and of the gymnasium envs: a bad value is a one-line ConfigError naming
the field (and, for the listed cases, what it allows): listed cases, then every keyword given values
of every class that is wrong for it (wrong type, out of range, nan/inf, unicode, 10 000 characters).
The same for the config leaves of train.py and evaluate.py: tests/cli/test_bad_input.py."""
import numpy as np
import pytest

from mmtorchrl import ConfigError
from mmtorchrl.envs import MotorEnv

LONG = 10_000  # characters of a "very long" value


def names_field(msg: str, key: str) -> bool:
    """The message starts with the field: the keyword (sensor_size), the config field it sets
    (env.sensor_size) or, for a name (motor), the group (motor.name)."""
    head = msg.split(":", 1)[0].split(" ", 1)[0].split("[", 1)[0]
    return head == key or key == head + ".name" or head.rpartition(".")[2] == key


def _short(text: str) -> str:
    return text if len(text) < 100 else f"{text[:80]}... ({len(text)} characters)"


def _bad_files(tmp_path):
    (tmp_path / "corrupt.png").write_bytes(b"not a png at all")
    np.save(tmp_path / "cube.npy", np.zeros((3, 3, 3)))
    np.save(tmp_path / "full.npy", np.ones((10, 10)))
    (tmp_path / "map.txt").write_text("0 1")
    return tmp_path


BAD = [
    (dict(motor="hovercraft"), "motor", "full_control, rotor, translator"),
    (dict(R=0.0), "motor.R", "> 0"),
    (dict(R=-3.0), "motor.R", "> 0"),
    (dict(lam=-0.1), "env.lam", ">= 0"),
    (dict(sensor_size=1), "env.sensor_size", ">= 2"),
    (dict(task="racing"), "task", "navigation, localization, timed_arrival"),
    (dict(world="moon"), "world", "free_space, square_channel, cross_channel"),
    (dict(world="{tmp}/nope.png"), "world", "not found"),
    (dict(world="{tmp}/corrupt.png"), "world", "is not a PNG image"),
    (dict(world="{tmp}/cube.npy"), "world", "2-D"),
    (dict(world="{tmp}/full.npy"), "world", "no free space"),
    (dict(world="{tmp}/map.txt"), "world", ".png, .npy"),
    (dict(num_envs=0), "env.num_envs", ">= 1"),
    (dict(max_steps=0), "env.max_steps", ">= 1"),
    (dict(device="tpu"), "env.device", "cpu"),
    (dict(backend="fortran"), "env.backend", "auto, torch, numba"),
    (dict(min_target_distance=0.5), "env.min_target_distance", ">= the arrival threshold"),
    (dict(min_target_distance=float("nan")), "env.min_target_distance", ">= the arrival threshold"),
    # a non-empty string is true in Python: brownian="maybe" and periodic="yes" must not pass as True
    (dict(brownian="maybe"), "env.brownian", "true or false"),
    (dict(world="square_channel", periodic="yes"), "world.periodic", "true or false"),
    (dict(rotational_noise=1), "env.rotational_noise", "true or false or null"),
    (dict(seed=-1), "env.seed", ">= 0"),
    (dict(threshold="abc"), "task.threshold", "a number > 0"),  # not a TypeError from the comparison
    (dict(task="timed_arrival", T_c=-1), "task.T_c", "a number >= 0"),
]


@pytest.mark.parametrize("kwargs,field,allowed", BAD, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD)])
def test_bad_input_gives_one_line_error_naming_field(tmp_path, kwargs, field, allowed):
    tmp = _bad_files(tmp_path)
    kwargs = {k: (v.format(tmp=tmp) if isinstance(v, str) else v) for k, v in kwargs.items()}
    with pytest.raises(ConfigError) as info:
        MotorEnv(**kwargs)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(field) and allowed in msg, msg


def test_lambda_zero_means_no_translational_noise_but_rotation_stays():
    env = MotorEnv(lam=0.0, num_envs=1)
    assert env.params.D_t == 0.0 and env.params.sigma_r == 0.0 and env.params.sigma_theta > 0


ENV_KINDS = {  # MotorEnv's keywords and what each takes
    "motor": ("full_control", "rotor", "translator"), "R": ">0|null", "world": "world",
    "task": ("navigation", "localization", "timed_arrival"), "num_envs": "int>=1", "lam": ">=0|null",
    "brownian": "bool", "max_steps": "int>=1|null", "device": "device", "seed": "int>=0|null", "D_t": ">=0|null",
    "translational_noise": "bool|null", "rotational_noise": "bool|null", "periodic": "bool",
    "sensor_size": "int>=2", "threshold": ">0", "T_c": ">=0", "target_range": ">0",
    "max_target_distance": ">0|null", "min_target_distance": ">=threshold|null",
    "backend": ("auto", "torch", "numba"),
}


GYM_KINDS = {"obs_mode": ("heading", "target"), "include_sensor": "bool|null"}


VECTOR_KINDS = {"num_envs": "int>=1", "autoreset_mode": ("NextStep", "SameStep")}


def python_bad_values(kind) -> list:
    """Python values that `kind` refuses (as bad_values, for keyword arguments)."""
    common = ["π", "ü", "🚀", "x" * LONG, [1], {"x": 1}]
    if isinstance(kind, tuple):
        return ["nope", "", 1, kind[0].upper(), [kind[0]], *common] + ([] if None in kind else [None])
    base, _, null = kind.partition("|")
    out = [] if null else [None]
    if base in ("world", "device"):
        return out + [*common, "", 1, "moon" if base == "world" else "tpu",
                      *(["/no/such/map.png", "no_such.npy"] if base == "world" else ["cuda:x", "meta"])]
    if base == "bool":
        return out + ["maybe", "yes", "false", 1, 0, 1.0, [True], *common]
    out += ["abc", "1", True, False, float("nan"), float("inf"), -float("inf"), 10**400, *common]
    if base.startswith("int"):
        out += [1.5, 2**63, -2**63, 1e30] + ([int(base[len("int>="):]) - 1] if ">=" in base else [])
    else:
        out += {">0": [0, -1.0], ">=0": [-1e-9], ">=threshold": [0.5, -1]}.get(base, [])
    return out


def test_every_bad_keyword_of_motor_env_is_one_line():
    failures = []
    for kw, kind in ENV_KINDS.items():
        for value in python_bad_values(kind):
            try:
                MotorEnv(**{kw: value})
                failures.append(f"{kw}={_short(repr(value))}: accepted")
            except ConfigError as e:
                msg = str(e)
                if "\n" in msg or len(msg) > 600 or not names_field(msg, kw):
                    failures.append(f"{kw}={_short(repr(value))}: {_short(msg)}")
            except Exception as e:
                failures.append(f"{kw}={_short(repr(value))}: {type(e).__name__}: {_short(str(e))}")
    assert not failures, f"{len(failures)}:\n" + "\n".join(failures[:40])
    with pytest.raises(ConfigError, match=r"^env\.lam / D_t: give at most one"):
        MotorEnv(lam=0.1, D_t=1.0)


def test_every_bad_keyword_of_the_gym_envs_is_one_line():
    import gymnasium

    import mmtorchrl.envs.gym  # noqa: F401  (registers the ids)

    single, vector = "mmtorchrl/Rotor-FreeSpace-v0", "mmtorchrl/FullControl-FreeSpace-Localization-v0"
    cases = [(gymnasium.make, single, kw, v) for kw, kind in {**ENV_KINDS, **GYM_KINDS}.items()
             if kw not in ("num_envs", "motor", "world", "task") for v in python_bad_values(kind)]
    cases += [(gymnasium.make, single, kw, v) for kw in ("motor", "world", "task") for v in ("nope", 1, "π")]
    cases += [(gymnasium.make, single, "num_envs", 4), (gymnasium.make, single, "nope", 1)]  # one motor; unknown
    cases += [(lambda i, **k: gymnasium.make_vec(i, vectorization_mode="vector_entry_point", **k), vector, kw, v)
              for kw, kind in VECTOR_KINDS.items() for v in python_bad_values(kind)]
    failures = []
    for make, env_id, kw, value in cases:
        try:
            make(env_id, **{kw: value}).close()
            failures.append(f"{env_id} {kw}={_short(repr(value))}: accepted")
        except ConfigError as e:
            msg = str(e)
            if "\n" in msg or len(msg) > 600 or not (names_field(msg, kw) or msg.startswith("env keywords: unknown")):
                failures.append(f"{env_id} {kw}={_short(repr(value))}: {_short(msg)}")
        except Exception as e:
            failures.append(f"{env_id} {kw}={_short(repr(value))}: {type(e).__name__}: {_short(str(e))}")
    assert not failures, f"{len(failures)} of {len(cases)}:\n" + "\n".join(failures[:40])
