"""Camera calibration, pointing recognition and synthetic gestures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from findrl.perception.pointing import (
    CameraCalibration,
    PointingConfig,
    PointingRecognizer,
    synthetic_pointing,
)

#: A camera on the robot's head looking at where people stand.
CAM = CameraCalibration.look_at(eye=(0.1, 0.0, 1.6), target=(1.8, 0.0, 1.0))
#: Where a person may stand (floor under the pointing shoulder, base frame).
PLACES = ((1.8, 0.0, 0.0), (1.5, -0.6, 0.0), (2.3, 0.7, 0.0), (1.6, 0.4, 0.1))


def _rotation(axis, deg):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = math.radians(deg)
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k


# ------------------------------------------------------------------------------------------
# Calibration
# ------------------------------------------------------------------------------------------
def test_look_at_is_a_camera_looking_at_its_target():
    target = np.array([1.8, 0.0, 1.0])
    # the target is straight ahead of the camera: on its +z axis
    p = CAM.to_camera(target)
    assert abs(p[0]) < 1e-12 and abs(p[1]) < 1e-12 and p[2] > 0
    # a point above the target is up in the image: OpenCV's y points down
    assert CAM.to_camera(target + np.array([0.0, 0.0, 0.5]))[1] < 0
    # the camera looks along base +x, so base +y (the robot's left) is the image's left: x < 0
    assert CAM.to_camera(target + np.array([0.0, 0.5, 0.0]))[0] < 0
    pts = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(CAM.to_base(CAM.to_camera(pts)), pts, atol=1e-12)


def test_calibration_round_trips_through_dict_and_file(tmp_path):
    assert CameraCalibration.from_dict(CAM.to_dict()) == CAM
    path = CAM.save(tmp_path / "cam.json")
    back = CameraCalibration.load(path)
    assert back == CAM and hash(back) == hash(CAM)
    np.testing.assert_array_equal(back.to_camera([1.0, 2.0, 3.0]), CAM.to_camera([1.0, 2.0, 3.0]))
    assert CameraCalibration.identity().to_base([1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"rotation": np.eye(3) * 1.01, "translation": [0, 0, 0]}, "not orthonormal"),
        ({"rotation": np.diag([1.0, 1.0, -1.0]), "translation": [0, 0, 0]}, "determinant -1"),
        ({"rotation": np.eye(2), "translation": [0, 0, 0]}, r"expected a 3x3 matrix, got shape"),
        ({"rotation": [["a"] * 3] * 3, "translation": [0, 0, 0]}, "expected a 3x3 matrix of num"),
        ({"rotation": np.eye(3), "translation": [0, 0]}, r"'translation' = \[0, 0\]: expected 3"),
        ({"rotation": np.eye(3), "translation": [0, 0, math.nan]}, "expected finite numbers"),
        ({"rotation": np.eye(3)}, "field 'translation': required key is missing"),
        ({"rotation": np.eye(3), "translation": [0, 0, 0], "scale": 2}, "'scale' = 2: unknown"),
    ],
)
def test_bad_calibrations_raise(raw, match):
    raw = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in raw.items()}
    with pytest.raises(ValueError, match=match):
        CameraCalibration.from_dict(raw, source="cam.json")
    with pytest.raises(ValueError, match=r"^cam\.json: "):
        CameraCalibration.from_dict(raw, source="cam.json")


def test_bad_calibration_files_and_look_at(tmp_path):
    path = tmp_path / "cam.json"
    path.write_text("[1, 2")
    with pytest.raises(ValueError, match=r"cam\.json: not a camera calibration"):
        CameraCalibration.load(path)
    path.write_text(json.dumps({"rotation": np.eye(3).tolist(), "translation": [0, 0]}))
    with pytest.raises(ValueError, match=r"cam\.json: field 'translation'"):
        CameraCalibration.load(path)
    with pytest.raises(ValueError, match="no viewing direction"):
        CameraCalibration.look_at((1, 1, 1), (1, 1, 1))
    with pytest.raises(ValueError, match="parallel to up"):
        CameraCalibration.look_at((0, 0, 3), (0, 0, 0))


def test_the_recogniser_needs_a_calibration(study_task):
    with pytest.raises(TypeError, match="expected a CameraCalibration"):
        PointingRecognizer(study_task, CAM.to_dict())  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_angle_deg": 0}, r"pointing\.max_angle_deg = 0: expected degrees in \(0, 90\]"),
        ({"ray": "head_wrist"}, "pointing.ray = 'head_wrist': allowed: shoulder_wrist, elbow"),
        ({"min_arm_length_m": -1}, "pointing.min_arm_length_m = -1"),
    ],
)
def test_pointing_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PointingConfig(**kwargs)


# ------------------------------------------------------------------------------------------
# Recognition
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("task_name", ["study_task", "kitchen_task"])
@pytest.mark.parametrize("ray", ["shoulder_wrist", "elbow_wrist"])
def test_exact_at_zero_noise_for_every_location(request, task_name, ray):
    task = request.getfixturevalue(task_name)
    rec = PointingRecognizer(task, CAM, ray=ray)
    rng = np.random.default_rng(0)
    for place in PLACES:
        for loc in task.location_names:
            kp = synthetic_pointing(task, CAM, loc, rng, person_position=place)
            assert rec.recognise(kp) == loc, (place, loc)
            assert rec.angles(kp)[loc] < 1e-5


@pytest.mark.parametrize("task_name", ["study_task", "kitchen_task"])
def test_pointing_away_is_a_miss(request, task_name):
    task = request.getfixturevalue(task_name)
    rec = PointingRecognizer(task, CAM)
    rng = np.random.default_rng(1)
    for i in range(50):
        kp = synthetic_pointing(task, CAM, None, rng, person_position=PLACES[i % len(PLACES)])
        assert rec.recognise(kp) is None
        assert min(rec.angles(kp).values()) > 40


def test_the_threshold_decides_between_a_location_and_a_miss(study_task):
    rng = np.random.default_rng(2)
    kp = synthetic_pointing(study_task, CAM, "shelf", rng, angle_noise_deg=6.0)
    off = PointingRecognizer(study_task, CAM).angles(kp)["shelf"]
    assert 0 < off < 30
    assert PointingRecognizer(study_task, CAM, max_angle_deg=off + 0.1).recognise(kp) == "shelf"
    assert PointingRecognizer(study_task, CAM, max_angle_deg=off - 0.1).recognise(kp) is None


def test_a_wrong_calibration_misreads_the_gesture(study_task):
    """The model must be calibrated for the room: a camera believed turned by 45 degrees about
    its vertical axis misreads the gestures; 10 degrees moves the rays too little to matter
    here (the locations are near the camera, so the rays' ends move little)."""

    def correct(calibration):
        rec = PointingRecognizer(study_task, calibration)
        rng = np.random.default_rng(3)
        n = 0
        for i in range(60):
            loc = study_task.location_names[i % 3]
            kp = synthetic_pointing(study_task, CAM, loc, rng, person_position=PLACES[i % 4])
            n += rec.recognise(kp) == loc
        return n

    def turned(deg):
        return CameraCalibration(CAM.rotation @ _rotation((0, 1, 0), deg), CAM.translation)

    assert correct(CAM) == 60
    assert correct(turned(10)) == 60
    assert correct(turned(45)) < 10


def test_missing_undetected_and_folded_keypoints(study_task):
    rec = PointingRecognizer(study_task, CAM, ray="elbow_wrist")
    kp = synthetic_pointing(study_task, CAM, "cabinet", np.random.default_rng(0))
    nan = np.full(3, np.nan)
    # an undetected elbow: the shoulder gives the ray
    assert rec.recognise({**kp, "elbow": nan}) == "cabinet"
    assert rec.recognise({"shoulder": kp["shoulder"], "wrist": kp["wrist"]}) == "cabinet"
    # an undetected wrist or shoulder: no gesture
    assert rec.recognise({**kp, "wrist": nan}) is None
    assert rec.angles({**kp, "shoulder": [0.0, np.nan, 1.0]}) is None
    # an arm not extended: no gesture
    assert rec.recognise({**kp, "wrist": kp["shoulder"] + 0.05, "elbow": nan}) is None
    # other joints of a pose model are ignored
    assert rec.recognise({**kp, "nose": [0.0, 0.0, 2.0]}) == "cabinet"
    with pytest.raises(ValueError, match=r"required keypoint 'wrist' is missing.*optional: elbow"):
        rec.recognise({"shoulder": kp["shoulder"], "elbow": kp["elbow"]})
    with pytest.raises(ValueError, match=r"keypoints: field 'shoulder' = \[1, 2\]: expected 3"):
        rec.recognise({**kp, "shoulder": [1, 2]})
    with pytest.raises(ValueError, match="expected a mapping"):
        rec.recognise([kp["shoulder"], kp["wrist"]])  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# Synthetic gestures
# ------------------------------------------------------------------------------------------
def test_synthetic_gestures_are_seeded(study_task):
    def draw(seed):
        rng = np.random.default_rng(seed)
        return synthetic_pointing(study_task, CAM, "drawer", rng, 0.03, 5.0)

    a, b, c = draw(4), draw(4), draw(5)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["wrist"], c["wrist"])
    # camera coordinates: back in the base frame the shoulder is where the person stands
    clean = synthetic_pointing(study_task, CAM, "drawer", np.random.default_rng(0))
    np.testing.assert_allclose(CAM.to_base(clean["shoulder"]), [1.8, 0.0, 1.4], atol=1e-12)
    arm = CAM.to_base(clean["wrist"]) - CAM.to_base(clean["shoulder"])
    assert math.isclose(float(np.linalg.norm(arm)), 0.6)


def _error_rate(task, rec, n, seed, **noise):
    rng = np.random.default_rng(seed)
    wrong = 0
    for i in range(n):
        loc = task.location_names[i % len(task.locations)]
        place = PLACES[i % len(PLACES)]
        kp = synthetic_pointing(task, CAM, loc, rng, person_position=place, **noise)
        wrong += rec.recognise(kp) != loc
    return wrong / n


def test_error_rate_grows_with_noise(study_task):
    rec = PointingRecognizer(study_task, CAM)
    by_position = [_error_rate(study_task, rec, 300, 6, position_noise_m=s) for s in (0, 0.03, 0.1)]
    by_angle = [_error_rate(study_task, rec, 300, 7, angle_noise_deg=s) for s in (0, 5, 15)]
    for rates in (by_position, by_angle):
        assert rates[0] == 0.0
        assert rates[0] <= rates[1] < rates[2]
        assert rates[2] > 0.3


def test_synthetic_pointing_validation(study_task):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"target = 'sofa'.*allowed: drawer, shelf, cabinet"):
        synthetic_pointing(study_task, CAM, "sofa", rng)
    with pytest.raises(ValueError, match=r"position_noise_m = -0\.1: expected a number >= 0"):
        synthetic_pointing(study_task, CAM, "shelf", rng, position_noise_m=-0.1)
    with pytest.raises(ValueError, match="within arm's reach"):
        synthetic_pointing(study_task, CAM, "shelf", rng, person_position=(0.9, 0.0, -0.4))
    with pytest.raises(ValueError, match="no direction that far"):
        synthetic_pointing(study_task, CAM, None, rng, miss_angle_deg=179.0)
    with pytest.raises(TypeError, match="expected a numpy Generator"):
        synthetic_pointing(study_task, CAM, "shelf", 0)  # type: ignore[arg-type]
