"""The ``logger`` group: TorchRL's loggers behind findrl's curves (findrl.utils.metrics)."""

from __future__ import annotations

import csv

import pytest
from hydra.errors import MissingConfigException

from findrl.cli.entry import validate_config
from findrl.config import compose, group
from findrl.utils import metrics
from findrl.utils.metrics import LoggerBackend, LoggerConfig, MetricsRecorder


def _scalars(path):
    return [(int(s), float(v)) for s, v in csv.reader(path.open())]


def test_default_logger_is_csv_and_writes_through_torchrl(tmp_path):
    cfg = group(compose(), "logger")
    assert cfg == LoggerConfig(backend=LoggerBackend.csv)
    rec = MetricsRecorder(tmp_path, "dqn", logger=cfg)
    rec.log(100, {"train/loss": 0.5, "eval/success_rate": float("nan")})
    rec.log(200, {"train/loss": 0.25, "eval/success_rate": 0.75})
    rec.write_csv()
    rec.close()
    scalars = tmp_path / "logs" / "dqn" / "scalars"
    assert _scalars(scalars / "train" / "loss.csv") == [(100, 0.5), (200, 0.25)]
    # a NaN (a metric not measured at that step) is not written as a point
    assert _scalars(scalars / "eval" / "success_rate.csv") == [(200, 0.75)]
    # the project's own wide table stays
    rows = list(csv.DictReader((tmp_path / "dqn.csv").open()))
    assert [r["train/loss"] for r in rows] == ["0.5", "0.25"]
    assert not (tmp_path / "tensorboard").exists()


def test_tensorboard_option_and_the_trainer_flag(tmp_path):
    cfg = group(compose(["logger=tensorboard"]), "logger")
    assert cfg.backend is LoggerBackend.tensorboard
    rec = MetricsRecorder(tmp_path / "a", "dagger", logger=cfg, tensorboard=True)
    assert list(rec.loggers) == [LoggerBackend.tensorboard]  # not twice
    rec.log(1, {"warmup/loss": 1.0})
    rec.close()
    assert list((tmp_path / "a" / "tensorboard" / "dagger").glob("events.out.tfevents.*"))
    # trainer.tensorboard=true beside the csv backend: both, as the curves were before
    both = MetricsRecorder(tmp_path / "b", "dqn", logger=LoggerConfig(), tensorboard=True)
    assert list(both.loggers) == [LoggerBackend.csv, LoggerBackend.tensorboard]
    both.log(1, {"train/loss": 1.0})
    both.close()
    assert (tmp_path / "b" / "logs" / "dqn" / "scalars" / "train" / "loss.csv").is_file()
    assert list((tmp_path / "b" / "tensorboard" / "dqn").glob("events.out.tfevents.*"))


@pytest.mark.parametrize("backend", ["wandb", "mlflow"])
def test_a_backend_without_its_package_is_a_clear_error(monkeypatch, backend):
    monkeypatch.setitem(metrics.BACKEND_PACKAGES, LoggerBackend(backend), "findrl_no_such_pkg")
    with pytest.raises(ValueError) as e:
        validate_config(compose([f"logger={backend}"]))
    msg = str(e.value)
    assert f"logger={backend}: needs the 'findrl_no_such_pkg' package" in msg
    assert "pip install findrl_no_such_pkg" in msg and "available here: csv" in msg


def test_bad_logger_values():
    with pytest.raises(MissingConfigException, match=r"logger/foo(.|\n)*csv(.|\n)*tensorboard"):
        compose(["logger=foo"])
    with pytest.raises(ValueError, match=r"logger.backend = 'foo': allowed: csv, tensorboard"):
        LoggerConfig(backend="foo")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"logger.project = '': expected a name"):
        LoggerConfig(project="")
