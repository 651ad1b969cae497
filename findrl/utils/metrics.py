"""Training curves: metrics by step, written as CSV and PNG (and TensorBoard through TorchRL's
logger), atomically, so a reader or a crash never sees half a file."""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from findrl.utils.atomic import atomic_write, atomic_write_text

log = logging.getLogger(__name__)


class MetricsRecorder:
    """Rows of namespaced metrics (``warmup/loss``, ``train/success_rate`` ...) by step."""

    def __init__(self, out_dir: str | Path, name: str, *, tensorboard: bool = False) -> None:
        self.out_dir, self.name = Path(out_dir), name
        self.rows: list[dict[str, float]] = []
        self._tb = None
        if tensorboard:
            from torchrl.record.loggers import TensorboardLogger

            self._tb = TensorboardLogger(exp_name=name, log_dir=str(self.out_dir / "tensorboard"))

    def log(self, step: int, metrics: Mapping[str, float]) -> None:
        row = {"step": float(step), **{k: float(v) for k, v in metrics.items()}}
        self.rows.append(row)
        if self._tb is not None:
            for k, v in metrics.items():
                self._tb.log_scalar(k, float(v), step=step)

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

    def plot(self, panels: Sequence[Sequence[str]], xlabel: str, title: str) -> Path:
        """One subplot per panel, each with its metrics as lines; saved as ``NAME.png``."""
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
        if self._tb is not None:
            self._tb.experiment.flush()


def fmt(metrics: Mapping[str, Any]) -> str:
    return " ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in metrics.items()
    )
