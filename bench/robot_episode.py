"""The simulated robot on a scripted trial: time per action and the images it makes.

Each repeat builds a fresh ``PybulletRobot`` (headless, TinyRenderer) for the task, places the
objects (seeded), and plays the physical part of a trial the way HEL's moves drive it:
point at the target's location, open it (the arm to the handle, then the scripted
trajectory), take the target out and show it (hand-camera PNG), hold up another object of a
kind, put it back and close the location; then ``execute`` of a whole ``verify_o`` move and a
scene view. Prints the median wall time of each action over the repeats, the simulation steps
per motion, and where the PNGs went (the first repeat's scene views and shown objects).

    python bench/robot_episode.py [--task find_study] [--repeats 5] [--out outputs/robot_episode]
"""

from __future__ import annotations

import argparse
import logging
import random
import statistics
import time
from collections import defaultdict
from pathlib import Path

from findrl.execution import RobotConfig, TextGenerator
from findrl.execution.pybullet_robot import PybulletRobot
from findrl.task import CLOSED_KINDS, load_task


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--task", default="find_study")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="outputs/robot_episode")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    task = load_task(args.task)
    out = Path(args.out).resolve()
    rng = random.Random(args.seed)
    placement = {o: rng.choice(task.location_names) for o in task.object_names}
    # the target: an object in a location that opens (the paper's drawer)
    closed = [x.name for x in task.locations if x.kind in CLOSED_KINDS]
    target = next(o for o, loc in placement.items() if loc in closed[:1]) if closed else None
    if target is None:
        target = task.object_names[0]
        placement[target] = task.location_names[0]
    loc = placement[target]
    other_kind = next(k.name for k in task.object_kinds if k.name != task.object(target).kind)
    print(
        f"task {task.name}: target {target} in {loc}; {len(placement)} objects placed; "
        f"median of {args.repeats} repeats"
    )

    times: dict[str, list[float]] = defaultdict(list)
    shown: list[Path] = []
    scenes: list[Path] = []

    def timed(name: str, fn):
        t0 = time.perf_counter()
        value = fn()
        times[name].append(time.perf_counter() - t0)
        return value

    for rep in range(args.repeats):
        cfg = RobotConfig(backend="pybullet", image_dir=str(out / f"repeat{rep}"), seed=args.seed)
        robot = timed("build room", lambda cfg=cfg: PybulletRobot(task, cfg))
        try:
            timed("reset", lambda robot=robot: robot.reset(placement))
            if rep == 0:
                scenes.append(robot.save_png(robot.render_scene(), "scene_start.png"))
            timed("point", lambda robot=robot: robot.point(loc))
            if task.location(loc).kind in CLOSED_KINDS:
                timed("open", lambda robot=robot: robot.open(loc))
            png = timed("take out and show", lambda robot=robot: robot.take_out_show(target, loc))
            if rep == 0:
                scenes.append(robot.save_png(robot.render_scene(), "scene_showing.png"))
                shown.append(png)
            rec = timed(
                "hold up (verify_ot)", lambda robot=robot: robot.execute("verify_ot", ot=other_kind)
            )
            if task.location(loc).kind in CLOSED_KINDS:
                timed("close (after put back)", lambda robot=robot: robot.close(loc))
            rec = timed(
                "execute verify_o",
                lambda robot=robot: robot.execute("verify_o", ot=target, l=loc),
            )
            if rep == 0:
                shown.append(rec.image)
                scenes.append(robot.save_png(robot.render_scene(), "scene_end.png"))
            timed("render scene", robot.render_scene)
            timed("render hand camera", robot.render_hand_camera)
        finally:
            robot.close()

    gen = TextGenerator(task, seed=args.seed)
    t0 = time.perf_counter()
    n = 2000
    for i in range(n):
        gen.generate("check", "verify_o", ot=target, l=loc, o=target, pointing=i % 2 == 0)
    times["text (one sentence)"].append((time.perf_counter() - t0) / n)

    width = max(len(k) for k in times)
    for name, values in times.items():
        print(f"  {name:<{width}}  {statistics.median(values) * 1e3:8.2f} ms")
    print(f"  ({RobotConfig().steps_per_motion} simulation steps per motion at 240 Hz)")
    print("PNGs:")
    for path in [*scenes, *shown]:
        if path is not None:
            print(f"  {path}")


if __name__ == "__main__":
    main()
