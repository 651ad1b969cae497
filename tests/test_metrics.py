from __future__ import annotations

import csv
import math

from findrl.utils.metrics import MetricsRecorder


def test_curves_as_csv_png_and_tensorboard(tmp_path):
    rec = MetricsRecorder(tmp_path, "dqn", tensorboard=True)
    for step in range(1, 6):
        rec.log(step * 100, {"train/loss": 1.0 / step, "train/success_rate": step / 5})
    rec.log(500, {"eval/success_rate": 0.9})
    rec.write_csv()
    rec.plot([["train/loss"], ["train/success_rate", "eval/success_rate"]], "episode", "t")
    rec.close()
    rows = list(csv.DictReader((tmp_path / "dqn.csv").open()))
    assert len(rows) == 6 and float(rows[0]["train/loss"]) == 1.0 and rows[-1]["train/loss"] == ""
    assert (tmp_path / "dqn.png").read_bytes()[:4] == b"\x89PNG"
    events = list((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
    xs, ys = rec.column("train/loss")
    assert xs == [100.0, 200.0, 300.0, 400.0, 500.0] and math.isclose(ys[-1], 0.2)
