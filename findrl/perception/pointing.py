"""Pointing recognition: which location a person points at, from body keypoints seen by a
calibrated camera (paper §5.1: "a pre-developed model ... calibrated for our experimental
environment"; 13.64% of the user study's gestures were detected incorrectly).

A pose model gives the pointing arm's keypoints in *camera coordinates* (metres; OpenCV's
convention: x right, y down, z forward). :class:`CameraCalibration` holds the extrinsics that
take them to the robot's base frame, where the task config gives each location's ``position``:
``p_base = R @ p_cam + t``. :class:`PointingRecognizer` casts the ray from the shoulder (or the
elbow) through the wrist and returns the location closest in angle to it, seen from the ray's
origin, if that angle is within ``max_angle_deg``; otherwise the person points at nothing the
task knows (a miss, ``None``). The angle is taken at the origin, not at the wrist: the arm turns
about the shoulder, so that angle is the gesture's own error, while seen from the wrist, part of
the way to the location, the same error looks about twice as large.

Keypoints: a mapping with ``"shoulder"`` and ``"wrist"`` (required) and ``"elbow"``
(optional), each three numbers; other keys (a pose model's other joints) are ignored. A required
key that is absent, or a value that is not three numbers, is a caller's error and raises
:class:`ValueError`; a NaN coordinate means the pose model did not see that joint, and the
gesture is not recognised (``None``; a NaN elbow falls back to the shoulder). An arm shorter
than ``min_arm_length_m`` from the ray's origin to the wrist is not extended: ``None``.

:func:`synthetic_pointing` makes gestures for tests and ``bench/pointing_noise.py``: a person
at a given place points at a location (or away from all of them), with angular error of the
gesture itself and position noise of the pose model's keypoints.

Example::

    >>> import numpy as np
    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> cam = CameraCalibration.look_at(eye=(0.1, 0.0, 1.6), target=(1.8, 0.0, 1.0))
    >>> rec = PointingRecognizer(task, cam)
    >>> kp = synthetic_pointing(task, cam, "shelf", np.random.default_rng(0))
    >>> rec.recognise(kp)
    'shelf'
"""

from __future__ import annotations

import enum
import json
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from findrl.task.spec import FindTask
from findrl.utils.atomic import atomic_write_text

__all__ = [
    "KEYPOINTS",
    "CameraCalibration",
    "PointingConfig",
    "PointingRecognizer",
    "Ray",
    "synthetic_pointing",
]

logger = logging.getLogger(__name__)

#: The keypoints the recogniser reads; ``elbow`` is optional.
KEYPOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist")


class Ray(enum.StrEnum):
    """Which arm segment gives the pointing ray (a StrEnum: Hydra configs take it)."""

    shoulder_wrist = "shoulder_wrist"
    elbow_wrist = "elbow_wrist"


_RAYS: tuple[str, ...] = tuple(Ray)
#: Tolerance of the orthonormality and determinant checks of a rotation.
_ROT_TOL = 1e-6


def _vector(value: Any, field: str, source: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{source}: field '{field}' = {value!r}: expected 3 numbers") from None
    if arr.shape != (3,):
        raise ValueError(
            f"{source}: field '{field}' = {value!r}: expected 3 numbers, got shape {arr.shape}"
        )
    return arr


class CameraCalibration:
    """Camera extrinsics: ``p_base = rotation @ p_cam + translation``.

    Args:
        rotation: 3x3, orthonormal with determinant +1 (a rotation, not a reflection).
        translation: 3 numbers, the camera's position in the base frame (metres).

    Raises:
        ValueError: naming the field, the value and what is expected.
    """

    def __init__(
        self,
        rotation: Sequence[Sequence[float]] | np.ndarray,
        translation: Sequence[float] | np.ndarray,
        source: str = "calibration",
    ) -> None:
        try:
            rot = np.asarray(rotation, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"{source}: field 'rotation' = {rotation!r}: expected a 3x3 matrix of numbers"
            ) from None
        if rot.shape != (3, 3):
            raise ValueError(
                f"{source}: field 'rotation' = {rotation!r}: expected a 3x3 matrix, got shape "
                f"{rot.shape}"
            )
        trans = _vector(translation, "translation", source)
        if not (np.isfinite(rot).all() and np.isfinite(trans).all()):
            raise ValueError(
                f"{source}: rotation {rot.tolist()} / translation {trans.tolist()}: expected "
                "finite numbers"
            )
        err = float(np.abs(rot @ rot.T - np.eye(3)).max())
        if err > _ROT_TOL:
            raise ValueError(
                f"{source}: field 'rotation' = {rot.tolist()}: not orthonormal (R @ R.T differs "
                f"from the identity by {err:.3g}; allowed {_ROT_TOL:g})"
            )
        det = float(np.linalg.det(rot))
        if abs(det - 1.0) > _ROT_TOL:
            raise ValueError(
                f"{source}: field 'rotation' = {rot.tolist()}: determinant {det:.6g}; a rotation "
                "has determinant +1 (-1 is a reflection: check the axis convention)"
            )
        self.rotation = rot
        self.translation = trans
        self.rotation.flags.writeable = False
        self.translation.flags.writeable = False

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def identity(cls) -> CameraCalibration:
        """A camera at the base frame's origin with its axes."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def look_at(
        cls,
        eye: Sequence[float],
        target: Sequence[float],
        up: Sequence[float] = (0.0, 0.0, 1.0),
    ) -> CameraCalibration:
        """A camera at ``eye`` (base frame) looking at ``target``, image "up" towards ``up``:
        camera z forward, x right, y down (OpenCV).

        Raises:
            ValueError: ``eye`` equals ``target`` or the view is parallel to ``up``.
        """
        e = _vector(eye, "eye", "look_at")
        f = _vector(target, "target", "look_at") - e
        u = _vector(up, "up", "look_at")
        if np.linalg.norm(f) < 1e-9:
            raise ValueError(f"look_at: eye = target = {e.tolist()}: no viewing direction")
        f = f / np.linalg.norm(f)
        right = np.cross(f, u)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError(
                f"look_at: viewing direction {f.tolist()} is parallel to up = {u.tolist()}; "
                "give another 'up'"
            )
        right /= np.linalg.norm(right)
        down = np.cross(f, right)
        return cls(np.stack([right, down, f], axis=1), e)

    # -- transforms -------------------------------------------------------------------------
    def to_base(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        """Camera coordinates (..., 3) to the base frame."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation

    def to_camera(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        """Base-frame coordinates (..., 3) to camera coordinates."""
        return (np.asarray(points, dtype=float) - self.translation) @ self.rotation

    # -- saving -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, list]:
        return {"rotation": self.rotation.tolist(), "translation": self.translation.tolist()}

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], source: str = "calibration") -> CameraCalibration:
        """Read :meth:`to_dict`'s mapping.

        Raises:
            ValueError: naming ``source``, the field and the value.
        """
        if not isinstance(raw, Mapping):
            raise ValueError(f"{source}: {raw!r}: expected a mapping with rotation, translation")
        allowed = {"rotation", "translation"}
        for key in raw:
            if key not in allowed:
                raise ValueError(
                    f"{source}: field {key!r} = {raw[key]!r}: unknown key; allowed: "
                    "rotation, translation"
                )
        for key in sorted(allowed):
            if key not in raw:
                raise ValueError(f"{source}: field {key!r}: required key is missing")
        return cls(raw["rotation"], raw["translation"], source=source)

    def save(self, path: str | Path) -> Path:
        """Write the calibration as JSON (atomically)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> CameraCalibration:
        """Read a file written by :meth:`save`.

        Raises:
            FileNotFoundError: no such file.
            ValueError: naming the file and the field, for an invalid one.
        """
        path = Path(path)
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not a camera calibration (invalid JSON: {e})") from e
        return cls.from_dict(raw, source=str(path))

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, CameraCalibration)
            and np.array_equal(self.rotation, other.rotation)
            and np.array_equal(self.translation, other.translation)
        )

    def __hash__(self) -> int:
        return hash((self.rotation.tobytes(), self.translation.tobytes()))

    def __repr__(self) -> str:
        return (
            f"CameraCalibration(rotation={self.rotation.tolist()}, t={self.translation.tolist()})"
        )


@dataclass
class PointingConfig:
    """How a pointing gesture is read (the ``perception.pointing`` knobs)."""

    #: The largest angle (degrees) between the arm's ray and a location that still counts.
    max_angle_deg: float = 15.0
    #: Which segment of the arm gives the ray.
    ray: Ray = Ray.shoulder_wrist
    #: A shorter origin-to-wrist distance (metres) is an arm not extended: no gesture.
    min_arm_length_m: float = 0.15

    def __post_init__(self) -> None:
        if not (isinstance(self.max_angle_deg, int | float) and 0 < self.max_angle_deg <= 90):
            raise ValueError(
                f"pointing.max_angle_deg = {self.max_angle_deg!r}: expected degrees in (0, 90]"
            )
        if self.ray not in _RAYS:
            raise ValueError(f"pointing.ray = {self.ray!r}: allowed: {', '.join(_RAYS)}")
        self.ray = Ray(self.ray)
        if not (isinstance(self.min_arm_length_m, int | float) and self.min_arm_length_m >= 0):
            raise ValueError(
                f"pointing.min_arm_length_m = {self.min_arm_length_m!r}: expected metres >= 0"
            )


class PointingRecognizer:
    """The location a pointing gesture singles out (see the module docstring).

    Args:
        task: gives the locations and their positions (base frame).
        calibration: the camera's extrinsics.
        max_angle_deg, ray, min_arm_length_m: as in :class:`PointingConfig`.
    """

    def __init__(
        self,
        task: FindTask,
        calibration: CameraCalibration,
        max_angle_deg: float = 15.0,
        ray: Ray = "shoulder_wrist",
        min_arm_length_m: float = 0.15,
    ) -> None:
        if not isinstance(calibration, CameraCalibration):
            raise TypeError(
                f"calibration = {calibration!r}: expected a CameraCalibration "
                "(CameraCalibration.from_dict / .load / .look_at)"
            )
        self.config = PointingConfig(max_angle_deg, ray, min_arm_length_m)
        self.task = task
        self.calibration = calibration
        self._names = task.location_names
        self._positions = np.array([loc.position for loc in task.locations], dtype=float)
        self._cos_max = math.cos(math.radians(self.config.max_angle_deg))

    @classmethod
    def from_config(
        cls, task: FindTask, calibration: CameraCalibration, config: PointingConfig
    ) -> PointingRecognizer:
        return cls(task, calibration, config.max_angle_deg, config.ray, config.min_arm_length_m)

    def _ray(self, keypoints: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
        """(origin, unit direction) in the base frame, or None when there is no gesture."""
        if not isinstance(keypoints, Mapping):
            raise ValueError(
                f"keypoints = {keypoints!r}: expected a mapping of keypoint name to 3 numbers "
                f"({', '.join(KEYPOINTS)})"
            )
        for key in ("shoulder", "wrist"):
            if key not in keypoints:
                raise ValueError(
                    f"keypoints: required keypoint {key!r} is missing (got "
                    f"{sorted(map(str, keypoints))}); required: shoulder, wrist; optional: elbow"
                )
        pts = {k: _vector(keypoints[k], k, "keypoints") for k in KEYPOINTS if k in keypoints}
        if np.isnan(pts["wrist"]).any() or np.isnan(pts["shoulder"]).any():
            logger.debug("pointing: shoulder or wrist not detected (NaN): no gesture")
            return None
        if any(np.isinf(p).any() for p in pts.values()):
            raise ValueError(f"keypoints = {keypoints!r}: infinite coordinate")
        origin = pts["shoulder"]
        if self.config.ray == "elbow_wrist":
            elbow = pts.get("elbow")
            if elbow is not None and not np.isnan(elbow).any():
                origin = elbow
        start = self.calibration.to_base(origin)
        d = self.calibration.to_base(pts["wrist"]) - start
        norm = float(np.linalg.norm(d))
        if norm < max(self.config.min_arm_length_m, 1e-9):
            logger.debug("pointing: arm not extended (%.3f m): no gesture", norm)
            return None
        return start, d / norm

    def angles(self, keypoints: Mapping[str, Any]) -> dict[str, float] | None:
        """The angle (degrees) between the pointing ray and each location, seen from the ray's
        origin; ``None`` when there is no gesture (NaN keypoints, arm not extended)."""
        ray = self._ray(keypoints)
        if ray is None:
            return None
        start, d = ray
        v = self._positions - start
        dist = np.linalg.norm(v, axis=1)
        cos = np.where(dist > 1e-9, (v @ d) / np.maximum(dist, 1e-9), -1.0)
        deg = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return {n: float(a) for n, a in zip(self._names, deg, strict=True)}

    def recognise(self, keypoints: Mapping[str, Any]) -> str | None:
        """The location pointed at, or ``None`` (no gesture, or no location within
        ``max_angle_deg`` of the ray).

        Raises:
            ValueError: ``shoulder`` or ``wrist`` is missing, or a keypoint is not 3 numbers.
        """
        angles = self.angles(keypoints)
        if angles is None:
            return None
        name, best = min(angles.items(), key=lambda kv: kv[1])
        return name if best <= self.config.max_angle_deg else None


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _perpendicular_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = _unit(np.cross(d, helper))
    return e1, np.cross(d, e1)


def synthetic_pointing(
    task: FindTask,
    calibration: CameraCalibration,
    target: str | None,
    rng: np.random.Generator,
    position_noise_m: float = 0.0,
    angle_noise_deg: float = 0.0,
    person_position: Sequence[float] = (1.8, 0.0, 0.0),
    shoulder_height_m: float = 1.4,
    arm_length_m: float = 0.6,
    elbow_fraction: float = 0.5,
    miss_angle_deg: float = 45.0,
) -> dict[str, np.ndarray]:
    """A pointing arm's keypoints in camera coordinates.

    The person stands at ``person_position`` (base frame, the floor under the pointing
    shoulder); the shoulder is ``shoulder_height_m`` above it and the straight arm points from
    it at ``target``'s position (``None``: a direction drawn uniformly at least
    ``miss_angle_deg`` away from every location, a gesture that points at nothing). The
    gesture's own error turns the direction by a 2-D normal offset of ``angle_noise_deg`` per
    axis; the pose model's error adds normal noise of ``position_noise_m`` per coordinate to
    each keypoint.

    Raises:
        ValueError: an unknown ``target`` (the message lists the locations), a negative noise,
            a non-positive arm length, a target within arm's reach of the shoulder, or no miss
            direction found.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng = {rng!r}: expected a numpy Generator (np.random.default_rng(seed))")
    if target is not None and not task.has("location", target):
        raise ValueError(
            f"target = {target!r}: not a location of task '{task.name}'; allowed: "
            f"{', '.join(task.location_names)} or None (a miss)"
        )
    for name, v in (("position_noise_m", position_noise_m), ("angle_noise_deg", angle_noise_deg)):
        if not v >= 0:
            raise ValueError(f"{name} = {v!r}: expected a number >= 0")
    if not arm_length_m > 0 or not 0 < elbow_fraction < 1:
        raise ValueError(
            f"arm_length_m = {arm_length_m!r}, elbow_fraction = {elbow_fraction!r}: expected "
            "a length > 0 and a fraction in (0, 1)"
        )
    floor = _vector(person_position, "person_position", "synthetic_pointing")
    shoulder = floor + np.array([0.0, 0.0, shoulder_height_m])
    positions = np.array([loc.position for loc in task.locations], dtype=float)
    if target is not None:
        to_target = np.asarray(task.location(target).position, dtype=float) - shoulder
        if np.linalg.norm(to_target) <= arm_length_m:
            raise ValueError(
                f"person_position = {floor.tolist()}: target {target!r} is within arm's reach "
                f"({arm_length_m} m) of the shoulder; stand further away"
            )
        d = _unit(to_target)
    else:
        towards = positions - shoulder
        towards /= np.linalg.norm(towards, axis=1, keepdims=True)
        cos_min = math.cos(math.radians(miss_angle_deg))
        for _ in range(1000):
            d = _unit(rng.normal(size=3))
            if (towards @ d).max() < cos_min:
                break
        else:
            raise ValueError(
                f"miss_angle_deg = {miss_angle_deg!r}: no direction that far from every "
                f"location of task '{task.name}' (try a smaller angle)"
            )
    if angle_noise_deg > 0:
        e1, e2 = _perpendicular_basis(d)
        a, b = rng.normal(0.0, math.radians(angle_noise_deg), size=2)
        theta = math.hypot(a, b)
        if theta > 0:
            d = math.cos(theta) * d + math.sin(theta) * (a * e1 + b * e2) / theta
    points = {
        "shoulder": shoulder,
        "elbow": shoulder + elbow_fraction * arm_length_m * d,
        "wrist": shoulder + arm_length_m * d,
    }
    if position_noise_m > 0:
        points = {k: p + rng.normal(0.0, position_noise_m, size=3) for k, p in points.items()}
    return {k: calibration.to_camera(p) for k, p in points.items()}
