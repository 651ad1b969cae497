"""Training curves: metrics by step, written as CSV and PNG atomically (a reader or a crash
never sees half a file), and through TorchRL's loggers (the ``logger`` config group).

=================  ==================================================  =====================
``logger=``        where TorchRL's logger writes (in the run folder)   needs
=================  ==================================================  =====================
``csv`` (default)  ``logs/NAME/scalars/KEY.csv`` (``CSVLogger``)       nothing
``tensorboard``    ``tensorboard/NAME/`` (``TensorboardLogger``)       tensorboard
``wandb``          a W&B run in ``wandb/`` (offline unless told)       wandb
``mlflow``         an MLflow run (``mlruns/`` unless ``tracking_uri``)  mlflow
=================  ==================================================  =====================

``NAME`` is the recorder's (``dagger``, ``dqn``). ``trainer.tensorboard: true`` adds TensorBoard
beside any other backend (its curves were always written; the flag keeps them).
"""

from __future__ import annotations

import csv
import enum
import importlib.util
import io
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from findrl.utils.atomic import atomic_write, atomic_write_text

log = logging.getLogger(__name__)


def window_mean(values: Sequence[float]) -> float:
    """The mean of a logging window's values; NaN for an empty window (nothing to report)."""
    return sum(values) / len(values) if values else math.nan


def episode_window_means(window: Mapping[str, Sequence[float]]) -> dict[str, float]:
    """What every trainer logs of its window of finished episodes and updates (``return``,
    ``success``, ``turns``, ``loss``): ``train/avg_reward``, ``train/success_rate``,
    ``train/avg_turns`` and ``train/loss``, each the window's mean (NaN when empty)."""
    return {
        "train/avg_reward": window_mean(window["return"]),
        "train/success_rate": window_mean(window["success"]),
        "train/avg_turns": window_mean(window["turns"]),
        "train/loss": window_mean(window["loss"]),
    }


class LoggerBackend(enum.StrEnum):
    csv = "csv"
    tensorboard = "tensorboard"
    wandb = "wandb"
    mlflow = "mlflow"


#: backend -> the package it needs (checked when the config is built, before any work)
BACKEND_PACKAGES: dict[LoggerBackend, str] = {
    LoggerBackend.tensorboard: "tensorboard",
    LoggerBackend.wandb: "wandb",
    LoggerBackend.mlflow: "mlflow",
}


def backend_available(backend: LoggerBackend) -> bool:
    package = BACKEND_PACKAGES.get(backend)
    return package is None or importlib.util.find_spec(package) is not None


@dataclass
class LoggerConfig:
    """TorchRL's logger of the training curves (the ``logger`` group)."""

    backend: LoggerBackend = LoggerBackend.csv
    #: ``wandb``: the project; ``mlflow``: the experiment (the recorder's name is appended).
    project: str = "findrl"
    #: ``wandb``: write the run locally only (``wandb sync`` uploads it later).
    offline: bool = True
    #: ``mlflow``: the tracking server or store; none: ``mlruns/`` in the run folder.
    tracking_uri: str | None = None

    def __post_init__(self) -> None:
        try:
            self.backend = LoggerBackend(self.backend)
        except ValueError:
            allowed = ", ".join(b.value for b in LoggerBackend)
            raise ValueError(f"logger.backend = {self.backend!r}: allowed: {allowed}") from None
        if not backend_available(self.backend):
            package = BACKEND_PACKAGES[self.backend]
            here = ", ".join(b.value for b in LoggerBackend if backend_available(b))
            raise ValueError(
                f"logger={self.backend.value}: needs the {package!r} package, which is not "
                f"installed (pip install {package}); available here: {here}"
            )
        if not self.project:
            raise ValueError("logger.project = '': expected a name")


def make_logger(cfg: LoggerConfig, out_dir: Path, name: str) -> Any:
    """The TorchRL logger of ``cfg.backend`` for the curves ``name`` in run folder ``out_dir``."""
    from torchrl.record.loggers import get_logger

    backend = cfg.backend
    if backend is LoggerBackend.csv:
        return get_logger("csv", str(out_dir / "logs"), name)
    if backend is LoggerBackend.tensorboard:
        return get_logger("tensorboard", str(out_dir / "tensorboard"), name)
    if backend is LoggerBackend.wandb:
        kwargs = {"project": cfg.project, "offline": cfg.offline, "save_dir": str(out_dir)}
        return get_logger("wandb", str(out_dir), name, wandb_kwargs=kwargs)
    from torchrl.record.loggers import MLFlowLogger

    uri = cfg.tracking_uri or (out_dir / "mlruns").resolve().as_uri()
    return MLFlowLogger(exp_name=f"{cfg.project}-{name}", tracking_uri=uri)


def _close_logger(logger: Any) -> None:
    """Flush (TensorBoard, CSV) or finish (W&B, MLflow) a TorchRL logger's experiment."""
    experiment = logger.experiment
    for method in ("flush", "finish"):
        if callable(getattr(experiment, method, None)):
            getattr(experiment, method)()
            return
    files = getattr(experiment, "files", None)  # CSVExperiment: one open file per scalar
    if files is not None:
        for f in files.values():
            f.close()
        files.clear()
        return
    if type(logger).__name__ == "MLFlowLogger":
        import mlflow

        mlflow.end_run()


class MetricsRecorder:
    """Rows of namespaced metrics (``warmup/loss``, ``train/success_rate`` ...) by step.

    The rows become ``NAME.csv`` and ``NAME.png`` (:meth:`write_csv`, :meth:`plot`; with
    ``plot`` false no figure is drawn, so no time goes to matplotlib); each row also goes to
    the TorchRL loggers: ``logger``'s backend (none: no TorchRL logger) and, with
    ``tensorboard``, TensorBoard.
    """

    def __init__(
        self,
        out_dir: str | Path,
        name: str,
        *,
        tensorboard: bool = False,
        logger: LoggerConfig | None = None,
        plot: bool = True,
    ) -> None:
        self.out_dir, self.name, self.draws = Path(out_dir), name, plot
        self.rows: list[dict[str, float]] = []
        backends = [] if logger is None else [logger.backend]
        if tensorboard and LoggerBackend.tensorboard not in backends:
            backends.append(LoggerBackend.tensorboard)
        base = logger or LoggerConfig()
        self.loggers: dict[LoggerBackend, Any] = {
            b: make_logger(
                LoggerConfig(b, base.project, base.offline, base.tracking_uri), self.out_dir, name
            )
            for b in backends
        }

    def log(self, step: int, metrics: Mapping[str, float]) -> None:
        row = {"step": float(step), **{k: float(v) for k, v in metrics.items()}}
        self.rows.append(row)
        for logger in self.loggers.values():
            for k, v in metrics.items():
                if not math.isnan(float(v)):
                    logger.log_scalar(k, float(v), step=step)

    def state(self) -> list[dict[str, float]]:
        return [dict(r) for r in self.rows]

    def load_state(self, rows: Sequence[Mapping[str, float]]) -> None:
        self.rows = [dict(r) for r in rows]

    def column(self, key: str) -> tuple[list[float], list[float]]:
        xs = [r["step"] for r in self.rows if key in r and not math.isnan(r[key])]
        ys = [r[key] for r in self.rows if key in r and not math.isnan(r[key])]
        return xs, ys

    def write_csv(self) -> Path:
        keys: list[str] = []
        for r in self.rows:
            keys += [k for k in r if k not in keys]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        for r in self.rows:
            w.writerow({k: r.get(k, "") for k in keys})
        return atomic_write_text(self.out_dir / f"{self.name}.csv", buf.getvalue())

    def plot(self, panels: Sequence[Sequence[str]], xlabel: str, title: str) -> Path | None:
        """One subplot per panel, each with its metrics as lines; saved as ``NAME.png`` (None,
        and nothing drawn, when the recorder was made with ``plot`` false)."""
        if not self.draws:
            return None
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
        for ax, keys in zip(axes[0], panels, strict=True):
            for k in keys:
                xs, ys = self.column(k)
                if xs:
                    ax.plot(xs, ys, label=k, marker="." if len(xs) < 60 else None)
            ax.set_xlabel(xlabel)
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
        fig.suptitle(title)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        return atomic_write(self.out_dir / f"{self.name}.png", lambda f: f.write(buf.getvalue()))

    def close(self) -> None:
        for logger in self.loggers.values():
            _close_logger(logger)


def fmt(metrics: Mapping[str, Any]) -> str:
    return " ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in metrics.items()
    )
