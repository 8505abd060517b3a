"""train.logger.backend: TorchRL's loggers (csv read back here; tensorboard in test_train.py and
tests/cli/test_runlog.py), the optional wandb and mlflow extras, and runlog's one line without TensorBoard."""
import importlib.util

import pytest
from helpers import cfg

from mmtorchrl.agents.trainer import train
from mmtorchrl.errors import ConfigError


def _csv(path):
    return [(int(step), float(value)) for step, value in (line.split(",") for line in path.read_text().splitlines())]


@pytest.mark.slow
def test_csv_backend_writes_every_scalar_and_the_hparams_and_runlog_says_it_needs_tensorboard(tmp_path, capsys):
    """backend=csv: <run dir>/csv/scalars/<tag>.csv holds each logged scalar as `frames,value` lines, the
    same values as the run's history; the flattened config is its hparams text; no TensorBoard folder,
    so no learning curve, and runlog says in one line that it reads TensorBoard's events."""
    from mmtorchrl.cli import runlog as runlog_cli

    s = train(cfg("train.logger.backend=csv"), run_dir=tmp_path)
    scalars = tmp_path / "csv" / "scalars"
    evals = [(h["frames"], h["eval/success_rate"]) for h in s["history"] if "eval/success_rate" in h]
    assert _csv(scalars / "eval" / "success_rate.csv") == [(f, pytest.approx(v)) for f, v in evals] and len(evals) == 2
    losses = [(h["frames"], h["critic_loss"]) for h in s["history"] if "critic_loss" in h]
    assert losses and _csv(scalars / "train" / "critic_loss.csv") == [(f, pytest.approx(v)) for f, v in losses]
    assert {p.parent.name for p in scalars.rglob("*.csv")} == {"train", "eval", "eval_target", "time", "hparam"}
    assert _csv(scalars / "hparam" / "best_eval_success.csv") == [(256, pytest.approx(s["best_eval_success"]))]
    hparams = (tmp_path / "csv" / "texts" / "hparams0.txt").read_text().splitlines()
    assert "agent.lr_actor: 0.001" in hparams and "train.logger.backend: csv" in hparams
    assert not (tmp_path / "tb").exists() and not (tmp_path / "learning_curve.png").exists()
    assert (tmp_path / "policy_map.png").stat().st_size > 10_000
    assert runlog_cli.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "train.logger.backend=tensorboard" in err, err


@pytest.mark.parametrize("backend", ["wandb", "mlflow"])
def test_an_extra_that_is_not_installed_is_one_line_naming_it(tmp_path, backend):
    if importlib.util.find_spec(backend) is not None:
        pytest.skip(f"{backend} is installed here")
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg(f"train.logger.backend={backend}"), run_dir=tmp_path)
    with pytest.raises(ConfigError) as info:
        tr.run()
    assert str(info.value) == (f"train.logger.backend: {backend} is not installed; install it with "
                               f"`pip install -e \".[{backend}]\"`")
    with pytest.raises(ConfigError, match="train.logger.backend: unknown 'visdom'; allowed: tensorboard, csv"):
        Trainer(cfg("train.logger.backend=visdom"), run_dir=tmp_path / "b")


@pytest.mark.slow
def test_wandb_offline_logs_the_runs_scalars(tmp_path, monkeypatch):
    """backend=wandb with WANDB_MODE=offline: the run's scalars reach wandb's run history (its offline
    run folder under <run dir>/wandb), with the config."""
    wandb = pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    seen = {}
    log = wandb.sdk.wandb_run.Run.log

    def spy(self, data, *a, **k):
        for key, v in data.items():
            seen.setdefault(key, []).append(v)
        return log(self, data, *a, **k)

    monkeypatch.setattr(wandb.sdk.wandb_run.Run, "log", spy)
    s = train(cfg("train.logger.backend=wandb", "train.logger.progress=false"), run_dir=tmp_path)
    evals = [h["eval/success_rate"] for h in s["history"] if "eval/success_rate" in h]
    assert seen["eval/success_rate"] == pytest.approx(evals) and "train/critic_loss" in seen
    assert list((tmp_path / "wandb").glob("offline-run-*"))


@pytest.mark.slow
def test_mlflow_logs_the_runs_scalars_in_the_run_dirs_file_store(tmp_path):
    mlflow = pytest.importorskip("mlflow")
    s = train(cfg("train.logger.backend=mlflow"), run_dir=tmp_path)
    client = mlflow.tracking.MlflowClient(tracking_uri=(tmp_path / "mlruns").as_uri())
    (exp,) = [e for e in client.search_experiments() if e.name == "mmtorchrl"]
    (run,) = client.search_runs([exp.experiment_id])
    history = client.get_metric_history(run.info.run_id, "eval/success_rate")
    evals = [(h["frames"], h["eval/success_rate"]) for h in s["history"] if "eval/success_rate" in h]
    assert [(m.step, m.value) for m in history] == [(f, pytest.approx(v)) for f, v in evals]
    assert run.data.params["agent.lr_actor"] == "0.001"
