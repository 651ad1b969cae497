"""Pointing recognition error against keypoint noise, gesture noise and calibration error.

For each task, ``--n`` seeded gestures per level (targets cycled over the task's locations, the
person at a random place in front of the furniture: x in [1.4, 2.4] m, y in [-0.8, 0.8] m,
shoulder 1.3-1.5 m high), read by ``PointingRecognizer`` with the shoulder->wrist and the
elbow->wrist ray. *Error* is the share of gestures whose location was wrong or missed (split
as wrong / missed); *false alarms* the share of ``--n`` gestures pointing away from every
location (at least 45 degrees) that were read as a location. Keypoint noise is normal per
coordinate (a pose model's error); gesture noise turns the arm by a normal angle per axis (the
person's own imprecision); calibration error turns the camera the recogniser believes in about
its vertical axis. The paper's robot read 13.64% of its user study's gestures wrongly.

Prints markdown tables, and the median time of one ``recognise`` call over repeats.

    python bench/pointing_noise.py [--n 2000] [--tasks find_study kitchen] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Sequence

import numpy as np

from findrl.perception.pointing import CameraCalibration, PointingRecognizer, synthetic_pointing
from findrl.task import FindTask, load_task

#: A camera on the robot's head, looking at where people stand.
CAMERA = CameraCalibration.look_at(eye=(0.1, 0.0, 1.6), target=(1.8, 0.0, 1.0))


def _gestures(
    task: FindTask, n: int, seed: int, pos_m: float, ang_deg: float, miss: bool = False
) -> list[tuple[str | None, dict[str, np.ndarray]]]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        target = None if miss else task.location_names[i % len(task.locations)]
        place = (rng.uniform(1.4, 2.4), rng.uniform(-0.8, 0.8), 0.0)
        kp = synthetic_pointing(
            task,
            CAMERA,
            target,
            rng,
            position_noise_m=pos_m,
            angle_noise_deg=ang_deg,
            person_position=place,
            shoulder_height_m=rng.uniform(1.3, 1.5),
        )
        out.append((target, kp))
    return out


def _rates(rec: PointingRecognizer, gestures: Sequence[tuple[str | None, dict]]) -> tuple:
    wrong = missed = 0
    for target, kp in gestures:
        got = rec.recognise(kp)
        if got is None:
            missed += 1
        elif got != target:
            wrong += 1
    n = len(gestures)
    return (wrong + missed) / n, wrong / n, missed / n


def _false_alarms(rec: PointingRecognizer, gestures: Sequence[tuple[str | None, dict]]) -> float:
    return sum(rec.recognise(kp) is not None for _, kp in gestures) / len(gestures)


def _yawed(deg: float) -> CameraCalibration:
    # about the camera's y axis (image down: close to the room's vertical)
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    yaw = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return CameraCalibration(CAMERA.rotation @ yaw, CAMERA.translation)


def _pct(x: float) -> str:
    return f"{100 * x:.2f}%"


def _table(
    task: FindTask,
    n: int,
    seed: int,
    title: str,
    levels: Sequence[tuple[str, float, float, float]],
) -> None:
    """One table; a level is (label, position noise m, angle noise deg, calibration yaw deg)."""
    print(f"\n#### {task.name}: {title} ({n} gestures per level)\n")
    print("| level | error shoulder->wrist (wrong / missed) | error elbow->wrist | false alarms |")
    print("|---|---|---|---|")
    for k, (label, pos, ang, yaw) in enumerate(levels):
        cam = CAMERA if yaw == 0 else _yawed(yaw)
        gest = _gestures(task, n, seed + 1000 * k, pos, ang)
        away = _gestures(task, n, seed + 1000 * k + 500, pos, ang, miss=True)
        sw = PointingRecognizer(task, cam, ray="shoulder_wrist")
        ew = PointingRecognizer(task, cam, ray="elbow_wrist")
        e, w, m = _rates(sw, gest)
        e2, _, _ = _rates(ew, gest)
        print(
            f"| {label} | {_pct(e)} ({_pct(w)} / {_pct(m)}) | {_pct(e2)} | "
            f"{_pct(_false_alarms(sw, away))} |"
        )


def _timing(task: FindTask, repeats: int) -> float:
    rec = PointingRecognizer(task, CAMERA)
    gest = _gestures(task, 1000, 0, 0.02, 5.0)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _, kp in gest:
            rec.recognise(kp)
        times.append((time.perf_counter() - t0) / len(gest))
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=2000, help="gestures per level")
    p.add_argument("--tasks", nargs="+", default=["find_study", "kitchen"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    print(
        f"pointing recognition, max_angle_deg=15, n={args.n} per level, seed={args.seed} "
        "(paper: 13.64% of the user study's gestures read wrongly)"
    )
    for name in args.tasks:
        task = load_task(name)
        _table(
            task,
            args.n,
            args.seed,
            "keypoint position noise (sd per coordinate), no gesture noise",
            [(f"{cm} cm", cm / 100, 0.0, 0.0) for cm in (0, 1, 2, 5, 10)],
        )
        _table(
            task,
            args.n,
            args.seed,
            "gesture angle noise (sd per axis), no keypoint noise",
            [(f"{deg} deg", 0.0, float(deg), 0.0) for deg in (0, 2, 5, 10, 15, 20)],
        )
        _table(
            task,
            args.n,
            args.seed,
            "both",
            [
                (f"{cm} cm + {deg} deg", cm / 100, float(deg), 0.0)
                for cm, deg in ((1, 2), (2, 5), (2, 8), (5, 5), (5, 10))
            ],
        )
        _table(
            task,
            args.n,
            args.seed,
            "calibration error (camera yaw), with 2 cm + 5 deg noise",
            [(f"{deg} deg off", 0.02, 5.0, float(deg)) for deg in (0, 5, 10, 20, 30)],
        )
        us = _timing(task, args.repeats) * 1e6
        print(f"\n{name}: recognise() median {us:.1f} us per call over {args.repeats} repeats")


if __name__ == "__main__":
    main()
