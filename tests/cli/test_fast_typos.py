"""A typo is answered at once: train.py's and evaluate.py's command-line checks (overrides, numbers,
protocol names, policy specs) run on Hydra alone, without importing torch, and answer in one line."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow  # each test starts train.py or evaluate.py


@pytest.mark.parametrize("script,args,line", [
    ("train.py", ["motor=hovercraft"], "error: motor: unknown option 'hovercraft'"),
    ("train.py", ["agent.batch_size=0"], "error: agent.batch_size: must be an integer >= 1, got 0"),
    ("train.py", ["agent.init_policy=nope"], "error: agent.init_policy: 'nope' is neither a checkpoint file"),
    ("train.py", ["agent.init_policy=baseline@rotor"], "error: agent.init_policy: 'baseline@rotor' is a classical"),
    ("evaluate.py", ["experiment=nope"], "error: experiment: unknown 'nope'; allowed: all, policy_maps,"),
    ("evaluate.py", ["experiment=[free_space,nope]"], "error: experiment: unknown 'nope'"),
    ("evaluate.py", ["policies=[nope]"], "error: policies[0]: 'nope' is neither a checkpoint file or run dir nor a "
                                         "shipped policy"),
    ("evaluate.py", ["policies=[baseline:foo]"], "error: policy 'baseline:foo': unknown baseline kind"),
    ("evaluate.py", ["policies=[baseline@hovercraft]"], "error: policy 'baseline@hovercraft': unknown motor"),
])
def test_typos_are_answered_without_torch(script, args, line, tmp_path):
    r = subprocess.run([sys.executable, "-X", "importtime", script, *args, f"hydra.run.dir={tmp_path}"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    err = [x for x in r.stderr.splitlines() if x.strip() and not x.startswith("import time:")]
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr[-2000:]
    imported = {x.rsplit("|", 1)[1].strip() for x in r.stderr.splitlines() if x.startswith("import time:")}
    assert "mmtorchrl.config_rules" in imported  # the check ran (and -X importtime lists what it loaded)
    assert "torch" not in imported and "torchrl" not in imported


def test_help_and_cfg_job_load_no_torch():
    for script, args in (("train.py", ["--help"]), ("train.py", ["--cfg", "job"]), ("evaluate.py", ["--help"])):
        r = subprocess.run([sys.executable, "-X", "importtime", script, *args], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        imported = {x.rsplit("|", 1)[1].strip() for x in r.stderr.splitlines() if x.startswith("import time:")}
        assert "hydra" in imported and "torch" not in imported, (script, args)
