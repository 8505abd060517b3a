"""train.py and evaluate.py: a bad command line is one `error:` line and exit status 2, refused by
the override check they run before Hydra starts (mmtorchrl.cli.overrides), which lets good command
lines through; evaluate.py runs an experiment end to end."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
CONF = str(ROOT / "conf")


@pytest.mark.slow
@pytest.mark.parametrize("script,override,line", [
    ("train.py", "agent.batch_size=0", "error: agent.batch_size: must be an integer >= 1, got 0"),
    ("evaluate.py", "policies=[no_such_policy]", "error: policies[0]: 'no_such_policy' is neither"),
    # an unknown config-group option: Hydra's own message is several lines (mmtorchrl.cli.check_overrides)
    ("train.py", "motor=hovercraft", "error: motor: unknown option 'hovercraft'; allowed: full_control, rotor, translator"),
    ("train.py", "-m motor=rotor,hovercraft", "error: motor: unknown option 'hovercraft'; allowed: full_control, rotor, translator"),
    ("train.py", "experiment=free_rotor_R7", "error: experiment: unknown option 'free_rotor_R7'; allowed: cross_full_control,"),
    ("train.py", "hydra/launcher=nope", "error: hydra/launcher: unknown option 'nope'; allowed: basic, joblib, local, slurm,"),
    ("evaluate.py", "evaluate=huge", "error: evaluate: unknown option 'huge'; allowed: paper, tiny"),
    # a key the config does not have, a malformed override: Hydra's messages are several lines too
    ("train.py", "train.log.progress=false",
     "error: train.log: no such config key; keys of train: threads, curriculum, eval, logger, checkpoint"),
    ("train.py", "experiment=free_rotor_R1 motor.RR=2", "error: motor.RR: no such config key; keys of motor: name, R,"),
    ("train.py", "-m motor.R=1,3 motor.RRR=1", "error: motor.RRR: no such config key; keys of motor: name, R,"),
    ("train.py", "agent.mlp_hidden=[1,", "error: agent.mlp_hidden=[1,: malformed override"),
    ("train.py", "device=cuda", "error: device: no such config key (did you mean env.device?)"),
    ("train.py", "world=map", "error: world.name: world=map needs the map file: world=map world.name=path/to/map.png"),
    ("train.py", "world=maps/maze.png", "error: world: unknown option 'maps/maze.png'; allowed: cross_channel, free_space, "
                                        "map, random, square_channel (a map file: world=map world.name=maps/maze.png)"),
    ("evaluate.py", "evaluate.budget=3", "error: evaluate.budget: no such config key; keys of evaluate:"),
    # accepted by Hydra but a no-op: it merges {} into the recipe's dict, which keeps every key it had
    ("train.py", "experiment=cross_translator imitation.demonstrator_params={}",
     "error: imitation.demonstrator_params={}: Hydra merges it into imitation.demonstrator_params instead of clearing it"),
])
def test_entry_points_print_one_line_and_exit_2(script, override, line, tmp_path):
    r = subprocess.run([sys.executable, script, *override.split(), f"hydra.run.dir={tmp_path}"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    err = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr
    if any(w in line for w in ("unknown option", "no such config key", "malformed", "merges")):  # refused before
        # Hydra starts, so before it writes the run dir
        assert not any(tmp_path.iterdir())


def test_override_check_lets_good_overrides_through():
    """Known options and keys, sweeps of them, additions, hydra's own keys and launcher plugins pass."""
    from mmtorchrl.cli.overrides import check_overrides

    for argv in (["motor=rotor", "motor.R=3"], ["-m", "world=square_channel,cross_channel", "motor.R=1,3,5"],
                 ["+train.note=hello"], ["experiment=_base"], ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
                 ["hydra.run.dir=/tmp/somewhere"], ["motor=glob(*)"], ["experiment=square_rotor_R5", "motor.R=3"],
                 ["imitation.demonstrator_params={}"], []):  # {} on an empty dict: nothing to keep
        check_overrides(CONF, "config", argv)  # raises SystemExit on a refused command line


def test_run_dir_check_reads_overrides_as_hydra_does(tmp_path):
    """check_run_dir (before Hydra writes .hydra/): +/++ prefixes, quotes, resume=null (a fresh run),
    hydra.mode=MULTIRUN; a dir without checkpoints or an interpolated one passes."""
    from mmtorchrl.cli.overrides import check_run_dir

    run, sweep = tmp_path / "run", tmp_path / "sweep"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.pt").write_bytes(b"x")
    (sweep / "0_job" / "checkpoints").mkdir(parents=True)
    (sweep / "0_job" / "checkpoints" / "last.pt").write_bytes(b"x")
    refused = ([f"hydra.run.dir={run}"], [f"++hydra.run.dir='{run}'"], ["resume=null", f"hydra.run.dir={run}"],
               ["-m", f"hydra.sweep.dir={sweep}", "motor.R=1,3"], ["hydra.mode=MULTIRUN", f"+hydra.sweep.dir={sweep}"])
    passed = ([f"resume={run}", f"hydra.run.dir={run}"], [f"++resume={run}", f"hydra.run.dir={run}"],
              [f"hydra.run.dir={tmp_path / 'new'}"], [f"hydra.run.dir={sweep}"], ["hydra.run.dir=${oc.env:HOME}/x"],
              ["-m", f"hydra.sweep.dir={run}"], [])
    for argv in refused:
        with pytest.raises(SystemExit) as e:
            check_run_dir(argv)
        assert e.value.code == 2, argv
    for argv in passed:
        check_run_dir(argv)


@pytest.mark.slow
def test_cli_runs_one_experiment(tmp_path):
    out = tmp_path / "cli"
    cmd = [sys.executable, str(ROOT / "evaluate.py"), "experiment=policy_maps", "evaluate=tiny",
           "policies=[baseline@rotor_R3,baseline:steer@full_control]", "progress=false", "tensorboard=false",
           f"hydra.run.dir={out}"]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads((out / "policy_maps" / "results.json").read_text())
    assert [p["spec"] for p in doc["policies"]] == ["baseline@rotor_R3", "baseline:steer@full_control"]
    with Image.open(out / "policy_maps" / "fig2_policy_maps.png") as im:
        im.verify()
