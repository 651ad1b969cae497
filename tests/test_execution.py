"""Execution: the robot's text generator and its robot backends (logging and pybullet)."""

from __future__ import annotations

import logging
import math
import random
import re

import matplotlib.image as mpimg
import numpy as np
import pytest
import yaml

from findrl.corpus.grammar import GrammarStyle, UtteranceContext, UtteranceGrammar
from findrl.execution import (
    ROBOT_STYLE,
    LoggingRobot,
    Motion,
    RobotConfig,
    TextGenerator,
    TextGeneratorConfig,
    make_robot,
)
from findrl.execution.pybullet_robot import PybulletRobot, colour_rgba, png_bytes
from findrl.paths import CONF_DIR
from findrl.task import CLOSED_KINDS, LocationKind, task_from_dict

#: Slots given to every HEL move (a move ignores the ones it does not use).
SLOTS = {"ot": "red_cup", "l": "drawer", "o": "red_cup"}
FILLER_WORDS = {"um", "uh", "well", "so", "okay", "hmm", "erm", "oh", "ah", "uhm"}
WORD = re.compile(r"[a-z']+")


def words(text: str) -> list[str]:
    return WORD.findall(text.lower())


# ------------------------------------------------------------------------------------------
# Text generator
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def corpus_vocabulary(study_task):
    """The words the corpus grammar uses for each HEL pair in the corpus' own (disfluent,
    synonym-rich) style, from many draws."""
    grammar = UtteranceGrammar(study_task, GrammarStyle())
    rng = random.Random(123)
    vocab = {}
    for action, da in study_task.hel_pairs:
        vocab[action, da] = {
            w
            for i in range(600)
            for w in words(
                grammar.realise(
                    "HEL", action, da, rng, context=UtteranceContext(pointing=i % 2 == 1), **SLOTS
                )
            )
        }
    return vocab


def test_every_hel_pair_is_worded_in_the_corpus_phrasing(study_task, corpus_vocabulary):
    gen = TextGenerator(study_task, seed=0)
    grammar = UtteranceGrammar(study_task, ROBOT_STYLE)
    rng = random.Random(0)
    for action, da in study_task.hel_pairs:
        for i in range(12):
            pointing = i % 2 == 1
            # moves that need no slot are also worded without any
            needs_slot = bool(study_task.hel_action(action).requires)
            kw = SLOTS if i % 3 or needs_slot else {}
            text = gen.generate(da, action, pointing=pointing, **kw)
            # the corpus grammar, drawn with the same stream, says exactly the same
            same = grammar.realise(
                "HEL", action, da, rng, context=UtteranceContext(pointing=pointing), **kw
            )
            assert text == same
            if da == "none":
                assert text == ""
                continue
            assert text[0].isupper() and text[-1] in ".?!", (action, da, text)
            unknown = set(words(text)) - corpus_vocabulary[action, da]
            assert not unknown, f"{action}/{da}: {text!r} has words the corpus does not use"


def test_slots_are_spoken_with_canonical_words(study_task):
    gen = TextGenerator(study_task, seed=1)
    checks = [gen.generate("query_yn", "verify_l", l="cabinet") for _ in range(30)]
    named = [t for t in checks if "cabinet" in t.lower()]
    assert named, checks
    # the clean style names the location by its canonical word, never a synonym
    assert not any(s in t.lower() for t in checks for s in ("cupboard", "closet"))
    shown = [gen.generate("check", "verify_o", o="green_ball", l="shelf") for _ in range(30)]
    assert any("green ball" in t.lower() for t in shown)
    assert not any("red" in t.lower() for t in shown)


def test_a_seeded_session_repeats(study_task):
    def session(gen: TextGenerator) -> list[str]:
        return [gen.generate(d, a, **SLOTS) for a, d in study_task.hel_pairs for _ in range(3)]

    first = session(TextGenerator(study_task, seed=7))
    assert session(TextGenerator(study_task, seed=7)) == first
    again = TextGenerator(study_task, seed=7)
    session(again)
    again.reset()
    assert session(again) == first
    assert session(TextGenerator(study_task, seed=8)) != first


def test_clean_by_default_and_configurable(study_task):
    clean = TextGenerator(study_task, seed=0)
    texts = [clean.generate(d, a, **SLOTS) for a, d in study_task.hel_pairs * 20]
    spoken = [t for t in texts if t]
    assert all("- " not in t for t in spoken), "no false starts"
    assert not [t for t in spoken if words(t)[0] in {"um", "uh", "erm", "uhm"}]
    chatty = TextGenerator.from_config(
        study_task, TextGeneratorConfig(seed=0, filler_prob=1.0, false_start_prob=1.0)
    )
    texts = [chatty.generate(d, a, **SLOTS) for a, d in study_task.hel_pairs * 20]
    spoken = [t for t in texts if t]
    with_filler = [t for t in spoken if words(t)[0] in FILLER_WORDS]
    assert len(with_filler) > 0.8 * len(spoken)
    assert sum("- " in t for t in spoken) > 0.5 * len(spoken)


@pytest.mark.parametrize(
    ("da", "action", "kw", "expected"),
    [
        ("check", "request_ot", {}, r"DA 'check' is not allowed .*allowed: query_w, query_yn"),
        ("check", "dance", {}, r"no HEL action 'dance'; allowed: none, request_ot"),
        ("check", "verify_l", {}, r"missing required slot 'l' \(the location\)"),
        ("check", "verify_l", {"l": "garage"}, r"slot 'l' = 'garage' .*allowed: drawer"),
        ("check", "verify_ot", {"ot": "vase"}, r"slot 'ot' = 'vase' .*allowed: red_cup"),
    ],
)
def test_bad_pairs_and_slots_raise(study_task, da, action, kw, expected):
    with pytest.raises(ValueError, match=expected):
        TextGenerator(study_task, seed=0).generate(da, action, **kw)


@pytest.mark.parametrize(
    ("kw", "expected"),
    [
        ({"filler_prob": 1.5}, r"text.filler_prob = 1.5: expected a probability in \[0, 1\]"),
        ({"synonym_prob": "often"}, r"text.synonym_prob = 'often'"),
        ({"seed": 1.5}, r"text.seed = 1.5: expected an integer"),
    ],
)
def test_text_config_is_validated(kw, expected):
    with pytest.raises(ValueError, match=expected):
        TextGeneratorConfig(**kw)


# ------------------------------------------------------------------------------------------
# The logging robot (backend "none")
# ------------------------------------------------------------------------------------------
PLACEMENT = {"red_cup": "drawer", "green_ball": "shelf", "yellow_ball": "cabinet"}


def test_logging_robot_records_the_physical_part_of_each_move(study_task, caplog):
    robot = make_robot(study_task, RobotConfig(backend="none"))
    assert isinstance(robot, LoggingRobot)
    robot.reset(PLACEMENT)
    with caplog.at_level(logging.INFO, logger="findrl.execution.robot"):
        rec = robot.execute("verify_l", l="drawer")
    assert [(a.motion, a.target) for a in rec.physical] == [
        (Motion.point, "drawer"),
        (Motion.open, "drawer"),
    ]
    assert "robot point drawer" in caplog.text and "robot open drawer" in caplog.text
    # an open surface is touched, not opened
    assert [a.motion for a in robot.execute("verify_l", l="shelf").physical] == [
        Motion.point,
        Motion.touch,
    ]
    # verify_ot holds up an object of the kind: the ball on the open shelf, not the one
    # behind the cabinet door
    rec = robot.execute("verify_ot", ot="ball")
    assert [(a.motion, a.target) for a in rec.physical] == [(Motion.hold_up, "green_ball")]
    # verify_o puts the held ball back, then takes out an object of the type and shows it
    rec = robot.execute("verify_o", ot="cup", l="drawer")
    assert [(a.motion, a.target) for a in rec.physical] == [
        (Motion.put_back, "green_ball"),
        (Motion.take_out_show, "red_cup"),
    ]
    assert rec.image is None  # no camera
    # a closed, unopened location is opened first; an empty one is only opened
    rec = robot.execute("verify_o", ot="cup", l="cabinet")
    assert [(a.motion, a.target) for a in rec.physical] == [
        (Motion.put_back, "red_cup"),
        (Motion.open, "cabinet"),
        (Motion.take_out_show, "yellow_ball"),
    ]
    for speech_only in ("none", "request_ot", "request_l", "acknowledge", "affirm", "negate"):
        assert robot.execute(speech_only, ot="red_cup", l="drawer").physical == ()
    assert len(robot.performed) == 10
    assert robot.close("drawer").motion is Motion.close
    robot.reset({})
    assert robot.performed == [] and robot.opened == set() and robot.held is None
    robot.close()
    with pytest.raises(RuntimeError, match="shut down"):
        robot.point("drawer")


@pytest.mark.parametrize(
    ("call", "error", "expected"),
    [
        (lambda r: r.point("garage"), ValueError, r"unknown location 'garage'.*allowed: drawer"),
        (lambda r: r.open("shelf"), ValueError, r"'shelf' is a shelf.*open: drawer, cabinet"),
        (lambda r: r.hold_up("purple_cup"), ValueError, r"unknown object 'purple_cup'"),
        (lambda r: r.hold_up("white_ball"), ValueError, r"'white_ball' is not in the room"),
        (
            lambda r: r.take_out_show("red_cup", "shelf"),
            ValueError,
            r"'red_cup' is in 'drawer' .*not in 'shelf'; objects in 'shelf': green_ball",
        ),
        (lambda r: r.reset({"vase": "drawer"}), ValueError, r"placement\['vase'\]: unknown"),
        (lambda r: r.reset({"red_cup": "attic"}), ValueError, r"placement\['red_cup'\] = 'attic'"),
        (lambda r: r.execute("dance"), KeyError, r"unknown hel 'dance'; allowed: none"),
        (lambda r: r.execute("verify_l"), ValueError, r"missing slot 'l'"),
        (lambda r: r.execute("verify_o", ot="cup"), ValueError, r"missing slot 'l'"),
        (lambda r: r.execute("verify_ot", ot="vase"), ValueError, r"slot 'ot' = 'vase'"),
    ],
)
def test_logging_robot_rejects_unknown_names(study_task, call, error, expected):
    robot = LoggingRobot(study_task, RobotConfig())
    robot.reset(PLACEMENT)
    with pytest.raises(error, match=expected):
        call(robot)


@pytest.mark.parametrize(
    ("kw", "expected"),
    [
        ({"backend": "ros"}, r"robot.backend = 'ros': allowed: none, pybullet"),
        ({"image_width": 0}, r"robot.image_width = 0: expected an integer from 16 to 4096"),
        ({"steps_per_motion": 2.5}, r"robot.steps_per_motion = 2.5"),
        ({"gui": "yes"}, r"robot.gui = 'yes': expected true or false"),
        ({"image_dir": " "}, r"robot.image_dir = ' ': expected a folder path"),
    ],
)
def test_robot_config_is_validated(kw, expected):
    with pytest.raises(ValueError, match=expected):
        RobotConfig(**kw)


# ------------------------------------------------------------------------------------------
# The simulated robot (backend "pybullet")
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim(study_task, tmp_path_factory):
    cfg = RobotConfig(backend="pybullet", image_dir=str(tmp_path_factory.mktemp("shown")))
    robot = make_robot(study_task, cfg)
    yield robot
    robot.close()


def pointing_error_deg(robot: PybulletRobot, location: str) -> float:
    pos, rot = robot.ee_pose()
    target, _ = robot.location_frame(location)
    to_target = (target - pos) / np.linalg.norm(target - pos)
    return math.degrees(math.acos(float(np.clip(rot[:, 2] @ to_target, -1.0, 1.0))))


def dominant_share(png, rgb: tuple[float, float, float]) -> float:
    """Share of the image's centre pixels closer to ``rgb`` than to every other task colour."""
    img = mpimg.imread(png)[..., :3]
    h, w, _ = img.shape
    centre = img[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3].reshape(-1, 3)
    palette = np.asarray([colour_rgba(c)[:3] for c in ("red", "green", "yellow", "white")])
    palette = np.vstack([palette, [0.45, 0.3, 0.18], [0.5, 0.5, 0.5]])  # wood, grey
    nearest = np.argmin(((centre[:, None, :] - palette[None]) ** 2).sum(-1), axis=1)
    want = int(np.argmin(((palette - np.asarray(rgb)) ** 2).sum(-1)))
    return float(np.mean(nearest == want))


def test_drawer_slides_out_and_back(sim):
    sim.reset(PLACEMENT)
    assert sim.joint_value("drawer") == pytest.approx(0.0, abs=1e-6)
    act = sim.open("drawer")
    assert sim.joint_value("drawer") > 0.15  # metres out on its prismatic joint
    assert act.ee_error < 0.02  # the hand stayed on the handle
    sim.close("drawer")
    assert sim.joint_value("drawer") < 0.005


def test_cabinet_door_swings_open_and_shut(sim):
    sim.reset(PLACEMENT)
    sim.open("cabinet")
    assert math.degrees(sim.joint_value("cabinet")) > 80.0
    sim.close("cabinet")
    assert math.degrees(sim.joint_value("cabinet")) < 2.0


@pytest.mark.parametrize("location", ["shelf", "drawer", "cabinet"])
def test_pointing_aims_the_hand_at_the_location(sim, location):
    sim.reset(PLACEMENT)
    act = sim.point(location)
    assert pointing_error_deg(sim, location) < 3.0
    assert act.ee_error < 0.01


def test_take_out_show_moves_the_object_out_and_photographs_it(sim):
    sim.reset(PLACEMENT)
    assert sim.inside("red_cup", "drawer") and sim.inside("yellow_ball", "cabinet")
    png = sim.take_out_show("red_cup", "drawer")
    assert [a.motion for a in sim.performed] == [Motion.open, Motion.take_out_show]
    assert png is not None and png.exists() and png.suffix == ".png"
    assert not sim.inside("red_cup", "drawer")
    where, _ = sim.location_frame("drawer")
    assert np.linalg.norm(sim.object_position("red_cup") - where) > 0.25
    assert dominant_share(png, colour_rgba("red")[:3]) > 0.6
    # the next motion puts the cup back first; the ball behind the door is shown in yellow
    png = sim.take_out_show("yellow_ball", "cabinet")
    assert sim.inside("red_cup", "drawer") and not sim.inside("yellow_ball", "cabinet")
    img = mpimg.imread(png)
    assert img.shape[:2] == (sim.cfg.image_height, sim.cfg.image_width)
    assert dominant_share(png, colour_rgba("yellow")[:3]) > 0.6


def test_execute_drives_the_simulation(sim):
    sim.reset(PLACEMENT)
    rec = sim.execute("verify_l", l="drawer")
    assert [a.motion for a in rec.physical] == [Motion.point, Motion.open]
    assert sim.joint_value("drawer") > 0.15
    rec = sim.execute("verify_ot", ot="ball")
    assert [(a.motion, a.target) for a in rec.physical] == [(Motion.hold_up, "green_ball")]
    pos, _ = sim.ee_pose()
    assert sim.object_position("green_ball")[2] > pos[2]  # held up above the hand
    rec = sim.execute("verify_o", ot="red_cup", l="drawer")
    assert rec.image is not None and dominant_share(rec.image, colour_rgba("red")[:3]) > 0.6
    assert sim.inside("green_ball", "shelf")


def test_kitchen_room_has_every_kind_and_works(kitchen_task, tmp_path):
    placement = {"red_mug": "counter", "white_bowl": "fridge", "black_bottle": "shelf"}
    with PybulletRobot(kitchen_task, RobotConfig(image_dir=str(tmp_path))) as robot:
        robot.reset(placement)
        kinds = {loc.kind for loc in kitchen_task.locations}
        assert {LocationKind.drawer, LocationKind.cabinet, LocationKind.fridge} <= kinds
        for loc in kitchen_task.locations:
            robot.point(loc.name)
            assert pointing_error_deg(robot, loc.name) < 3.0
            if loc.kind in CLOSED_KINDS:
                robot.open(loc.name)
                assert robot.joint_value(loc.name) > 0.15
        png = robot.take_out_show("red_mug", "counter")
        assert png is not None and not robot.inside("red_mug", "counter")
        assert dominant_share(png, colour_rgba("red")[:3]) > 0.5
        # the wall shelf at 1.5 m is beyond the arm: the bottle stays and no image is made
        assert robot.take_out_show("black_bottle", "shelf") is None
        assert "out of reach" in robot.performed[-1].note
        assert robot.held is None and robot.inside("black_bottle", "shelf")


def porch_task(locations):
    raw = yaml.safe_load((CONF_DIR / "task" / "find_study.yaml").read_text())
    raw["name"] = "porch"
    raw["locations"] = locations
    raw["object_kinds"].append({"name": "vase"})
    raw["colours"].append("mauve")
    raw["objects"].append({"kind": "vase", "colour": "mauve"})
    return task_from_dict(raw, source="test")


def test_table_and_basket_rooms_build(tmp_path, caplog):
    task = porch_task(
        [
            {"name": "table", "kind": "table", "position": [0.7, -0.3, 0.75]},
            {"name": "basket", "kind": "basket", "position": [0.6, 0.35, 0.45]},
            {"name": "counter", "kind": "counter", "position": [0.65, 0.0, 0.9]},
        ]
    )
    with (
        caplog.at_level(logging.WARNING),
        PybulletRobot(task, RobotConfig(image_dir=str(tmp_path))) as robot,
    ):
        # a kind without a shape and a colour without an RGBA are drawn, with a warning
        assert "object kind 'vase' has no shape" in caplog.text
        assert "unknown colour 'mauve'" in caplog.text
        robot.reset({"green_ball": "basket", "red_cup": "table", "mauve_vase": "counter"})
        assert robot.inside("green_ball", "basket") and robot.inside("red_cup", "table")
        assert robot.inside("mauve_vase", "counter")
        assert [a.motion for a in robot.execute("verify_l", l="basket").physical] == [
            Motion.point,
            Motion.touch,
        ]
        png = robot.take_out_show("green_ball", "basket")
        assert dominant_share(png, colour_rgba("green")[:3]) > 0.5


def test_a_location_at_the_robot_base_is_refused(tmp_path):
    task = porch_task([{"name": "table", "kind": "table", "position": [0.1, 0.05, 0.7]}])
    with pytest.raises(ValueError, match=r"'table' position \(0.1, 0.05, 0.7\) is within 0.25 m"):
        PybulletRobot(task, RobotConfig(image_dir=str(tmp_path)))


def script(robot: PybulletRobot) -> list[bytes]:
    robot.reset(PLACEMENT)
    robot.execute("verify_l", l="cabinet")
    png = robot.take_out_show("red_cup", "drawer")
    robot.execute("verify_ot", ot="ball")
    return [png.read_bytes()]


def test_a_seeded_run_repeats_exactly(study_task, tmp_path):
    runs = []
    for i in range(2):
        with PybulletRobot(study_task, RobotConfig(image_dir=str(tmp_path / str(i)))) as robot:
            robot.reset(PLACEMENT)
            start = robot.object_position("red_cup")
            images = script(robot)
            runs.append((robot.joint_states(), robot.object_position("red_cup"), images, start))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]
    # the seed places the objects (a little jitter within their places)
    with (
        PybulletRobot(study_task, RobotConfig(seed=1, image_dir=str(tmp_path / "s1"))) as other,
        PybulletRobot(study_task, RobotConfig(seed=0, image_dir=str(tmp_path / "s0"))) as first,
    ):
        other.reset(PLACEMENT)
        first.reset(PLACEMENT)
        a, b = other.object_position("red_cup"), first.object_position("red_cup")
        assert not np.array_equal(a, b)
        assert np.array_equal(b, runs[0][3])


def test_two_robots_do_not_interfere(study_task, tmp_path):
    a = PybulletRobot(study_task, RobotConfig(image_dir=str(tmp_path / "a")))
    b = PybulletRobot(study_task, RobotConfig(image_dir=str(tmp_path / "b")))
    try:
        a.reset(PLACEMENT)
        b.reset({"green_ball": "drawer"})
        a.open("drawer")
        assert a.joint_value("drawer") > 0.15 and b.joint_value("drawer") == 0.0
        b.open("cabinet")
        assert a.joint_value("cabinet") == 0.0
        a.close()
        # b's simulation lives on after a's is shut down
        png = b.take_out_show("green_ball", "drawer")
        assert dominant_share(png, colour_rgba("green")[:3]) > 0.6
    finally:
        a.close()
        b.close()


def test_png_bytes_round_trip_and_colours(tmp_path, caplog):
    img = np.random.default_rng(0).integers(0, 256, size=(9, 13, 3), dtype=np.uint8)
    path = tmp_path / "x.png"
    path.write_bytes(png_bytes(img))
    back = (mpimg.imread(path)[..., :3] * 255).round().astype(np.uint8)
    assert np.array_equal(back, img)
    with pytest.raises(ValueError, match=r"shape \(2, 2\).*expected \(H, W, 3\) uint8"):
        png_bytes(np.zeros((2, 2), np.uint8))
    with caplog.at_level(logging.WARNING):
        assert colour_rgba("mauve") == colour_rgba("grey")
    assert "unknown colour 'mauve'" in caplog.text


def test_pybullet_prints_nothing_on_the_console():
    # pybullet's C code prints its build time and "argv[0]=": the session's console is the person's
    import subprocess
    import sys

    code = (
        "from findrl.task import load_task\n"
        "from findrl.execution import PybulletRobot, RobotConfig\n"
        "import tempfile\n"
        "r = PybulletRobot(load_task('find_study'), RobotConfig(image_dir=tempfile.mkdtemp()))\n"
        "r.shutdown()\n"
        "print('done')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "done\n" and "build time" not in proc.stderr
