"""The names a command line may give (motor types, baseline kinds, evaluation protocols) and the
parsing of a policy spec: light enough for train.py's and evaluate.py's checks, which run before
torch is imported. The modules that implement them import their names from here."""
from __future__ import annotations

from pathlib import Path

from mmtorchrl.errors import ConfigError, shown

MOTOR_TYPES = ("full_control", "rotor", "translator")
BASELINE_KINDS = ("auto", "steer", "cone", "planner", "explorer", "timed", "dp")
EXPERIMENTS = ("policy_maps", "steering", "local", "free_space", "localization", "channels", "timed_arrival",
               "generalisation")
FAMILIES = ("obstacles", "porous", "maze", "channel")  # generated worlds (mmtorchrl/physics/generators.py)
MIXED = "mixed"  # world.family of a stack of maps of every family in turn (world.maps >= 4)
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"  # the shipped policies, <name>.pt


def parse_baseline(spec: str):
    """'baseline[:kind][@motor[_R<r>]]' -> (kind, motor or None, R or None)."""
    if not isinstance(spec, str) or not spec.startswith("baseline"):
        raise ConfigError(f"policy: {shown(spec)} is not a baseline name (baseline[:kind][@motor[_R<r>]])")
    rest = spec[len("baseline"):]
    motor = R = None
    if "@" in rest:
        rest, m = rest.split("@", 1)
        if "_R" in m and m.rsplit("_R", 1)[1].replace(".", "", 1).isdigit():
            m, r = m.rsplit("_R", 1)
            R = float(r)
        motor = m
        if motor not in MOTOR_TYPES:
            raise ConfigError(f"policy {shown(spec)}: unknown motor {shown(motor)}; allowed: {', '.join(MOTOR_TYPES)}")
    kind = rest[1:] if rest.startswith(":") else ("auto" if rest == "" else None)
    if kind not in BASELINE_KINDS:
        raise ConfigError(f"policy {shown(spec)}: unknown baseline kind; write baseline[:kind][@motor[_R<r>]] "
                          f"with kind in {', '.join(BASELINE_KINDS)}")
    return kind, motor, R


def list_pretrained() -> list:
    """Names of the policies shipped in mmtorchrl/pretrained/ (load them with load_policy(name))."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt"))


def path_exists(path) -> bool:
    """Path(path).exists(), False for a path the OS cannot even look up (a name over 255 bytes, a NUL byte)."""
    try:
        return Path(str(path)).exists()
    except (OSError, ValueError):
        return False


def check_policy_spec(spec, field: str = "policies", baselines: bool = True) -> None:
    """A policy spec names a baseline (`parse_baseline`), an existing file or run dir, or a shipped policy;
    anything else is a one-line ConfigError naming `field` (what the file holds is checked when it is loaded).
    With baselines=False (a spec whose weights are wanted) a baseline is refused too."""
    spec = str(spec)
    if spec.startswith("baseline") and not baselines:
        raise ConfigError(f"{field}: {shown(spec)} is a classical controller, which has no weights; "
                          f"name a shipped policy, a policy or checkpoint file or a run dir")
    if spec.startswith("baseline"):
        parse_baseline(spec)
    elif not path_exists(spec) and spec not in list_pretrained():
        raise ConfigError(f"{field}: {shown(spec, 80)} is neither a checkpoint file or run dir nor a shipped policy "
                          f"({', '.join(list_pretrained()) or 'none shipped'})"
                          + (" nor baseline[:kind][@motor[_R<r>]]" if baselines else ""))


def experiment_names(experiment) -> list:
    """The protocols of `experiment`: "all", one name or a non-empty list of names."""
    names = list(EXPERIMENTS) if experiment == "all" else (
        [experiment] if isinstance(experiment, str) else list(experiment) if isinstance(experiment, (list, tuple))
        else None)
    if not names:
        raise ConfigError(f"experiment: must be all, a protocol or a non-empty list of them, got {shown(experiment)}; "
                          f"allowed: all, {', '.join(EXPERIMENTS)}")
    for nme in names:
        if not isinstance(nme, str) or nme not in EXPERIMENTS:
            raise ConfigError(f"experiment: unknown {shown(nme)}; allowed: all, {', '.join(EXPERIMENTS)}")
    return names
