"""A simulated robot in a pybullet room built from the task config (backend ``pybullet``).

The room: every location of the task becomes furniture at its ``position`` (the centre of the
space its objects are kept in, robot base frame), turned so its front faces the robot:

* ``drawer``: a chest with a drawer on a **prismatic** joint that slides toward the robot;
* ``cabinet`` / ``fridge``: a box with a door on a **revolute** joint (a vertical hinge);
* ``shelf``, ``counter``, ``table``, ``basket``: static surfaces (a basket is an open box).

Furniture is generated as URDF text in a temporary folder; the objects are cups and mugs
(cylinders), balls (spheres), bowls, plates, bottles and spoons in the task's colours. The arm
is pybullet_data's KUKA iiwa, its base fixed on a 0.35 m pedestal at the origin. Motions are
joint trajectories (inverse kinematics with ``calculateInverseKinematics``, iterated on a
kinematic twin of the arm, then position-controlled joint motors stepped through the
simulation); drawers and doors are driven by their joint motors along a scripted trajectory
while the hand follows the handle. ``take_out_show`` ends with the object held in front of the
robot and the hand camera's image (TinyRenderer) saved as a PNG: the paper's display screen.

Simplifications, on purpose: contacts are switched off (the scripted arm has no motion planner,
and furniture in a small room would otherwise jam its neighbours' doors), and objects are
kinematic: they keep their place, ride along in a drawer, and follow the hand while held (the
grasp itself is not simulated). A target the arm cannot reach (the kitchen's wall shelf at
1.5 m) is approached as closely as inverse kinematics gets; the distance left is the record's
``ee_error`` and a warning, and an object out of reach is not taken (no image).

Each robot has its own pybullet client (DIRECT, headless, unless ``gui``), so several can
coexist in one process; a run is deterministic given the config's seed and the calls.

Example::

    >>> from findrl.task import load_task
    >>> robot = PybulletRobot(load_task("find_study"), RobotConfig(backend="pybullet"))
    >>> robot.reset({"red_cup": "drawer"})
    >>> png = robot.take_out_show("red_cup", "drawer")   # opens the drawer first
    >>> robot.close()
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import logging
import math
import os
import random
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from PIL import Image

from findrl.execution.robot import MotionResult, RobotBackend, RobotConfig
from findrl.task import FindTask, LocationKind
from findrl.utils.atomic import atomic_write


@contextlib.contextmanager
def _c_output_silenced(*fds: int):
    """pybullet's C code writes "argv[0]=" to stdout at each connection and its build time to
    stderr on import; in an interactive session those are the person's console: send them
    nowhere (file descriptors ``fds``, default stdout)."""
    fds = fds or (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:  # no such descriptor (a detached process): nothing to protect
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                if _LIBC is not None:  # C's buffered output goes to /dev/null, not the console
                    _LIBC.fflush(None)
    finally:
        for fd, old in zip(fds, saved, strict=True):
            os.dup2(old, fd)
            os.close(old)


try:
    _LIBC: ctypes.CDLL | None = ctypes.CDLL(None)
except OSError:  # no C library to load by that name (Windows): C buffers are not flushed
    _LIBC = None


with _c_output_silenced(1, 2):
    import pybullet
import pybullet_data  # noqa: E402 - after pybullet, whose import prints
from pybullet_utils.bullet_client import BulletClient  # noqa: E402

__all__ = ["COLOURS", "PybulletRobot", "colour_rgba", "png_bytes"]

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: RGBA of the colour names task configs use; other names are drawn grey (with a warning).
COLOURS: Mapping[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.10, 0.10, 1.0),
    "green": (0.10, 0.65, 0.15, 1.0),
    "yellow": (0.95, 0.85, 0.10, 1.0),
    "white": (0.97, 0.97, 0.97, 1.0),
    "blue": (0.12, 0.25, 0.85, 1.0),
    "black": (0.06, 0.06, 0.06, 1.0),
    "orange": (0.95, 0.50, 0.08, 1.0),
    "purple": (0.50, 0.15, 0.65, 1.0),
    "pink": (0.95, 0.55, 0.70, 1.0),
    "brown": (0.45, 0.28, 0.12, 1.0),
    "grey": (0.5, 0.5, 0.5, 1.0),
    "gray": (0.5, 0.5, 0.5, 1.0),
}
_GREY = COLOURS["grey"]
_WOOD = (0.62, 0.45, 0.28, 1.0)
_DARK_WOOD = (0.45, 0.30, 0.18, 1.0)
_HANDLE = (0.25, 0.25, 0.28, 1.0)
_FRIDGE = (0.88, 0.90, 0.92, 1.0)

_T = 0.015  # panel thickness (m)
_TIME_STEP = 1.0 / 240.0
_ARM_FORCE = 300.0
_MAX_JOINT_SPEED = 2.0  # rad/s, average over a motion
_JOINT_FORCE = 400.0
#: Home pose of the arm: upright, the hand in front of the base looking forward and down.
_HOME = (0.0, 0.35, 0.0, -1.75, 0.0, 1.05, 0.0)
#: The arm stands on a pedestal (part of the robot: its foot is the origin), so that it
#: reaches kitchen cabinets as well as a low drawer.
_PEDESTAL = 0.35
_SHOULDER = np.array([0.0, 0.0, _PEDESTAL + 0.36])
_EE_LINK = 6
#: The hand camera sits in the flange's rim (the link-7 mesh ends 0.048 m out; its inside is
#: not drawn) and looks along the hand's axis at the held object.
_CAMERA_OFFSET = 0.03
#: Held objects sit this far beyond the flange frame, plus their own half size.
_GRIP = 0.11
_REACH_WARN = 0.05  # metres left to a target before it counts as out of reach
_FOLLOW_WAYPOINTS = 16  # IK waypoints of the hand on a moving handle


def colour_rgba(name: str) -> tuple[float, float, float, float]:
    """RGBA of a colour name; an unknown name is grey (with a warning)."""
    rgba = COLOURS.get(name.lower())
    if rgba is None:
        log.warning("unknown colour %r: drawn grey; known: %s", name, ", ".join(COLOURS))
        return _GREY
    return rgba


@dataclass(frozen=True)
class _Shape:
    kind: Literal["cylinder", "sphere", "box"]
    radius: float = 0.0
    height: float = 0.0
    half_extents: Vec3 = (0.0, 0.0, 0.0)

    @property
    def half_height(self) -> float:
        if self.kind == "sphere":
            return self.radius
        return self.height / 2 if self.kind == "cylinder" else self.half_extents[2]

    @property
    def footprint(self) -> float:
        """Diameter of the circle it needs on a surface."""
        if self.kind == "box":
            return 2 * math.hypot(self.half_extents[0], self.half_extents[1])
        return 2 * self.radius

    @property
    def extent(self) -> float:
        return max(self.footprint / 2, self.half_height)


#: Shapes of object kinds by name (cups and balls of the user study, kitchen things).
_KIND_SHAPES: Mapping[str, _Shape] = {
    "cup": _Shape("cylinder", radius=0.035, height=0.09),
    "mug": _Shape("cylinder", radius=0.04, height=0.09),
    "glass": _Shape("cylinder", radius=0.03, height=0.10),
    "ball": _Shape("sphere", radius=0.035),
    "bowl": _Shape("cylinder", radius=0.06, height=0.05),
    "plate": _Shape("cylinder", radius=0.08, height=0.015),
    "bottle": _Shape("cylinder", radius=0.03, height=0.12),
    "spoon": _Shape("box", half_extents=(0.07, 0.0125, 0.006)),
}
_DEFAULT_SHAPE = _Shape("box", half_extents=(0.03, 0.03, 0.03))


def _shape_of(kind: str) -> _Shape:
    shape = _KIND_SHAPES.get(kind)
    if shape is None:
        log.warning(
            "object kind %r has no shape: drawn as a 6 cm box; shaped kinds: %s",
            kind,
            ", ".join(_KIND_SHAPES),
        )
        return _DEFAULT_SHAPE
    return shape


@dataclass(frozen=True)
class _Dims:
    """Inner size of a location: depth (away from the robot), width, height."""

    depth: float
    width: float
    height: float


_DIMS: Mapping[LocationKind, _Dims] = {
    LocationKind.drawer: _Dims(0.30, 0.40, 0.12),
    LocationKind.cabinet: _Dims(0.32, 0.34, 0.34),
    LocationKind.fridge: _Dims(0.40, 0.44, 0.50),
    LocationKind.shelf: _Dims(0.30, 0.60, 0.30),
    LocationKind.counter: _Dims(0.45, 0.70, 0.30),
    LocationKind.table: _Dims(0.55, 0.75, 0.30),
    LocationKind.basket: _Dims(0.25, 0.34, 0.10),
}
#: An open surface's top lies this far below the location's position (objects stand on it).
_SURFACE_DROP = 0.06
_DRAWER_TRAVEL = 0.20  # m the drawer slides out
_DOOR_OPEN = math.radians(95.0)
_FRONT_TILT = math.radians(35.0)
#: Locations reached into from above (open tops); the others from the front.
_TOP_ACCESS = frozenset(
    {LocationKind.drawer, LocationKind.basket, LocationKind.counter, LocationKind.table}
)


# ------------------------------------------------------------------------------------------
# URDF text of the furniture
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Box:
    centre: Vec3
    size: Vec3
    rgba: tuple[float, float, float, float]


def _link_xml(name: str, boxes: Sequence[_Box], mass: float) -> str:
    parts = [f'  <link name="{name}">']
    parts.append(
        f'    <inertial><origin xyz="0 0 0"/><mass value="{mass}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
    )
    for i, b in enumerate(boxes):
        xyz = " ".join(f"{v:.5f}" for v in b.centre)
        size = " ".join(f"{v:.5f}" for v in b.size)
        rgba = " ".join(f"{v:.3f}" for v in b.rgba)
        parts.append(
            f'    <visual><origin xyz="{xyz}"/><geometry><box size="{size}"/></geometry>'
            f'<material name="{name}_m{i}"><color rgba="{rgba}"/></material></visual>'
        )
        parts.append(
            f'    <collision><origin xyz="{xyz}"/><geometry><box size="{size}"/></geometry>'
            "</collision>"
        )
    parts.append("  </link>")
    return "\n".join(parts)


def _joint_xml(
    name: str,
    kind: Literal["prismatic", "revolute"],
    child: str,
    origin: Vec3,
    axis: Vec3,
    upper: float,
) -> str:
    xyz = " ".join(f"{v:.5f}" for v in origin)
    ax = " ".join(f"{v:g}" for v in axis)
    return (
        f'  <joint name="{name}" type="{kind}"><parent link="base"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{ax}"/>'
        f'<limit lower="0" upper="{upper:.5f}" effort="{_JOINT_FORCE}" velocity="2"/>'
        '<dynamics damping="1.0"/></joint>'
    )


def _robot_xml(name: str, body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n{body}\n</robot>\n'


def _open_box(d: _Dims, rgba, *, front: bool, top: bool, floor_gap: float) -> list[_Box]:
    """Panels around the inner box (centre at the origin); ``floor_gap`` > 0 adds a plinth
    from the bottom panel down to the floor."""
    hd, hw, hh = d.depth / 2, d.width / 2, d.height / 2
    boxes = [
        _Box((hd + _T / 2, 0, 0), (_T, d.width + 2 * _T, d.height + 2 * _T), rgba),  # back
        _Box((0, hw + _T / 2, 0), (d.depth, _T, d.height + 2 * _T), rgba),  # left
        _Box((0, -hw - _T / 2, 0), (d.depth, _T, d.height + 2 * _T), rgba),  # right
        _Box((0, 0, -hh - _T / 2), (d.depth, d.width, _T), rgba),  # bottom
    ]
    if top:
        boxes.append(_Box((0, 0, hh + _T / 2), (d.depth, d.width, _T), rgba))
    if front:
        boxes.append(_Box((-hd - _T / 2, 0, 0), (_T, d.width + 2 * _T, d.height + 2 * _T), rgba))
    if floor_gap > 0.005:
        z = -hh - _T - floor_gap / 2
        boxes.append(_Box((0, 0, z), (d.depth + 2 * _T, d.width + 2 * _T, floor_gap), rgba))
    return boxes


@dataclass
class _Place:
    """One location as built: its body, its joint and where things go in it."""

    name: str
    kind: LocationKind
    position: np.ndarray
    yaw: float
    dims: _Dims
    body: int = -1
    #: The movable link (drawer or door) and its joint index (both the same index).
    joint: int | None = None
    open_value: float = 0.0
    #: The link objects ride on: -1 (the body) or the drawer's link.
    carrier: int = -1
    #: Where the handle is, in the movable link's frame.
    handle: Vec3 = (0.0, 0.0, 0.0)
    #: The joint's origin (the drawer's closed place, the door's hinge) in the body frame.
    joint_origin: Vec3 = (0.0, 0.0, 0.0)

    @property
    def orientation(self) -> Quat:
        return (0.0, 0.0, math.sin(self.yaw / 2), math.cos(self.yaw / 2))

    @property
    def forward(self) -> np.ndarray:
        """Unit vector from the robot toward the location (its local +x)."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])

    @property
    def surface_z(self) -> float:
        """Height of the surface objects stand on, in the location's frame."""
        if self.kind in (LocationKind.drawer, LocationKind.cabinet, LocationKind.fridge):
            return -self.dims.height / 2
        if self.kind is LocationKind.basket:
            return -self.dims.height / 2
        return -_SURFACE_DROP


def _furniture_urdf(place: _Place) -> str:
    """URDF of one location; the base frame is the centre of its storage space."""
    d, kind = place.dims, place.kind
    z_centre = float(place.position[2])
    if kind is LocationKind.drawer:
        # A chest: a hollow carcass around the drawer, standing on the floor.
        carcass = _Dims(d.depth + 0.02, d.width + 0.02, d.height + 0.03)
        gap = max(0.0, z_centre - carcass.height / 2 - _T)
        base = _open_box(carcass, _WOOD, front=False, top=True, floor_gap=gap)
        hd, hw, hh = d.depth / 2, d.width / 2, d.height / 2
        tray = [
            _Box((0, 0, -hh - _T / 2 + 0.005), (d.depth, d.width, _T), _DARK_WOOD),
            _Box((hd - _T / 2, 0, 0), (_T, d.width, d.height), _DARK_WOOD),
            _Box((0, hw - _T / 2, 0), (d.depth, _T, d.height), _DARK_WOOD),
            _Box((0, -hw + _T / 2, 0), (d.depth, _T, d.height), _DARK_WOOD),
            # the front panel covers the carcass opening; the handle is a bar on it
            _Box((-hd - 0.01 - _T / 2, 0, 0), (_T, d.width + 0.05, d.height + 0.05), _WOOD),
            _Box((-hd - 0.01 - _T - 0.02, 0, 0), (0.02, 0.14, 0.02), _HANDLE),
        ]
        place.handle = (-hd - 0.01 - _T - 0.03, 0.0, 0.0)
        place.open_value, place.joint, place.carrier = _DRAWER_TRAVEL, 0, 0
        body = "\n".join(
            [
                _link_xml("base", base, 0.0),
                _link_xml("drawer", tray, 1.0),
                # axis -x: a positive joint value slides the drawer toward the robot
                _joint_xml("slide", "prismatic", "drawer", (0, 0, 0), (-1, 0, 0), 0.8 * d.depth),
            ]
        )
        return _robot_xml(place.name, body)
    if kind in (LocationKind.cabinet, LocationKind.fridge):
        rgba = _FRIDGE if kind is LocationKind.fridge else _WOOD
        bottom = z_centre - d.height / 2 - _T
        gap = bottom if bottom < 0.9 else 0.0  # low ones stand on the floor, high ones hang
        base = _open_box(d, rgba, front=False, top=True, floor_gap=gap)
        hd, hw = d.depth / 2, d.width / 2
        door_w, door_h = d.width + 2 * _T, d.height + 2 * _T
        # The door's frame is its hinge, at the front left edge; the panel extends to -y.
        door = [
            _Box((-_T / 2, -door_w / 2, 0), (_T, door_w, door_h), rgba),
            _Box((-_T - 0.02, -door_w + 0.04, 0), (0.02, 0.02, min(0.16, door_h * 0.5)), _HANDLE),
        ]
        place.handle = (-_T - 0.03, -door_w + 0.04, 0.0)
        place.open_value, place.joint = _DOOR_OPEN, 0
        place.joint_origin = (-hd, hw + _T, 0.0)
        body = "\n".join(
            [
                _link_xml("base", base, 0.0),
                _link_xml("door", door, 1.0),
                # axis -z: a positive angle swings the free edge toward the robot
                _joint_xml("hinge", "revolute", "door", place.joint_origin, (0, 0, -1), 1.75),
            ]
        )
        return _robot_xml(place.name, body)
    top = place.surface_z
    if kind is LocationKind.shelf:
        # Low: a bookcase (uprights and a back down to the floor); high: a wall shelf.
        wall = z_centre > 1.2
        z0 = top - 0.06 if wall else -z_centre  # the lowest point, in this frame
        height = top + 0.35 - z0
        boxes = [
            _Box((0, 0, top - _T / 2), (d.depth, d.width, _T), _WOOD),
            _Box((d.depth / 2 + _T / 2, 0, z0 + height / 2), (_T, d.width, height), _DARK_WOOD),
            _Box((0, d.width / 2 + _T / 2, z0 + height / 2), (d.depth, _T, height), _WOOD),
            _Box((0, -d.width / 2 - _T / 2, z0 + height / 2), (d.depth, _T, height), _WOOD),
        ]
        if not wall:
            boxes.append(_Box((0, 0, top + 0.32), (d.depth, d.width, _T), _WOOD))
            if top + z_centre > 0.4:  # a lower board too
                boxes.append(_Box((0, 0, z0 + 0.1), (d.depth, d.width, _T), _WOOD))
    elif kind is LocationKind.counter:
        h = z_centre + top
        boxes = [
            _Box((0, 0, top - 0.02), (d.depth, d.width, 0.04), (0.80, 0.78, 0.74, 1.0)),
            _Box((0, 0, top - 0.04 - (h - 0.04) / 2), (d.depth - 0.03, d.width, h - 0.04), _WOOD),
        ]
    elif kind is LocationKind.table:
        h = z_centre + top
        boxes = [_Box((0, 0, top - 0.015), (d.depth, d.width, 0.03), _WOOD)]
        for sx in (-1, 1):
            for sy in (-1, 1):
                boxes.append(
                    _Box(
                        (sx * (d.depth / 2 - 0.04), sy * (d.width / 2 - 0.04), top - h / 2),
                        (0.04, 0.04, h - 0.03),
                        _DARK_WOOD,
                    )
                )
    else:  # basket: an open box
        boxes = _open_box(d, (0.70, 0.55, 0.30, 1.0), front=True, top=False, floor_gap=0.0)
    return _robot_xml(place.name, _link_xml("base", boxes, 0.0))


# ------------------------------------------------------------------------------------------
# Small geometry helpers
# ------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ValueError("zero-length direction")
    return v / n


def _quat_pointing(z: np.ndarray, x_hint: np.ndarray | None = None) -> Quat:
    """An orientation whose z axis is ``z`` and whose x axis is as near ``x_hint`` as can be
    (default: horizontal, so the image's up is the world's up)."""
    z = _unit(np.asarray(z, dtype=float))
    if x_hint is None:
        up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([1.0, 0.0, 0.0])
        x = np.cross(up, z)
    else:
        x = np.asarray(x_hint, dtype=float) - z * float(np.dot(x_hint, z))
    x = _unit(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z], axis=1)
    return _quat_from_matrix(r)


def _quat_from_matrix(r: np.ndarray) -> Quat:
    """(x, y, z, w) of a rotation matrix (Shepperd's method: divide by the largest term)."""
    tr = float(np.trace(r))
    if tr > 0:
        k = math.sqrt(tr + 1.0) * 2
        q = (r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1], k * k / 4)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        k = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = (k * k / 4, r[0, 1] + r[1, 0], r[0, 2] + r[2, 0], r[2, 1] - r[1, 2])
    elif r[1, 1] > r[2, 2]:
        k = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = (r[0, 1] + r[1, 0], k * k / 4, r[1, 2] + r[2, 1], r[0, 2] - r[2, 0])
    else:
        k = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = (r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], k * k / 4, r[1, 0] - r[0, 1])
    x, y, z, w = (float(v) / k for v in q)
    return (x, y, z, w)


def _smooth(t: float) -> float:
    t = min(1.0, max(0.0, t))
    return t * t * (3.0 - 2.0 * t)


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG file bytes of an ``(H, W, 3)`` ``uint8`` image (no metadata: the same image gives
    the same bytes), encoded by Pillow."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(
            f"png_bytes: image of shape {rgb.shape} and dtype {rgb.dtype}: expected (H, W, 3) uint8"
        )
    buf = io.BytesIO()
    # Pillow writes no time stamp or text chunk unless asked: the bytes depend on the pixels only
    Image.fromarray(np.ascontiguousarray(rgb)).save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------
# The robot
# ------------------------------------------------------------------------------------------
@dataclass
class _Attached:
    """An object following a link: its position in that link's frame (upright when held)."""

    body: int
    link: int
    offset: Vec3


class PybulletRobot(RobotBackend):
    """Backend ``pybullet``: a KUKA iiwa arm in a simulated room built from the task."""

    def __init__(self, task: FindTask, cfg: RobotConfig) -> None:
        super().__init__(task, cfg)
        self.image_dir = Path(cfg.image_dir).resolve()
        self._images = 0
        mode = pybullet.GUI if cfg.gui else pybullet.DIRECT
        with _c_output_silenced():
            self._p = BulletClient(connection_mode=mode)
        self._tmp = tempfile.TemporaryDirectory(prefix="findrl-room-")
        try:
            self._build()
        except BaseException:
            self._do_shutdown()
            raise

    # -- building the room ------------------------------------------------------------------
    def _build(self) -> None:
        p = self._p
        p.resetSimulation()
        p.setTimeStep(_TIME_STEP)
        p.setGravity(0, 0, -9.81)
        # The same solver settings in every client: a run repeats exactly.
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, numSolverIterations=50)
        data = Path(pybullet_data.getDataPath())
        self.floor = p.loadURDF(str(data / "plane.urdf"))
        p.changeVisualShape(self.floor, -1, rgbaColor=(0.78, 0.78, 0.74, 1.0))
        self.places: dict[str, _Place] = {}
        for loc in self.task.locations:
            pos = np.asarray(loc.position, dtype=float)
            if math.hypot(pos[0], pos[1]) < 0.25:
                raise ValueError(
                    f"task '{self.task.name}': location {loc.name!r} position {loc.position} "
                    "is within 0.25 m of the robot's base (the origin); the robot needs room"
                )
            place = _Place(
                name=loc.name,
                kind=loc.kind,
                position=pos,
                yaw=math.atan2(pos[1], pos[0]),
                dims=_DIMS[loc.kind],
            )
            urdf = Path(self._tmp.name) / f"{loc.name}.urdf"
            urdf.write_text(_furniture_urdf(place))
            place.body = p.loadURDF(
                str(urdf),
                basePosition=pos.tolist(),
                baseOrientation=place.orientation,
                useFixedBase=True,
            )
            if place.joint is not None:
                p.setJointMotorControl2(
                    place.body, place.joint, pybullet.POSITION_CONTROL, 0.0, force=_JOINT_FORCE
                )
            self.places[loc.name] = place
        self.objects: dict[str, int] = {}
        self.shapes: dict[str, _Shape] = {}
        for obj in self.task.objects:
            shape = _shape_of(obj.kind)
            rgba = colour_rgba(obj.colour)
            if shape.kind == "sphere":
                vis = p.createVisualShape(pybullet.GEOM_SPHERE, radius=shape.radius, rgbaColor=rgba)
                col = p.createCollisionShape(pybullet.GEOM_SPHERE, radius=shape.radius)
            elif shape.kind == "cylinder":
                vis = p.createVisualShape(
                    pybullet.GEOM_CYLINDER, radius=shape.radius, length=shape.height, rgbaColor=rgba
                )
                col = p.createCollisionShape(
                    pybullet.GEOM_CYLINDER, radius=shape.radius, height=shape.height
                )
            else:
                vis = p.createVisualShape(
                    pybullet.GEOM_BOX, halfExtents=shape.half_extents, rgbaColor=rgba
                )
                col = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=shape.half_extents)
            # Static (mass 0) and kinematic: the robot moves them; nothing pushes them.
            self.objects[obj.name] = p.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=col,
                baseVisualShapeIndex=vis,
                basePosition=self._parking(obj.name),
            )
            self.shapes[obj.name] = shape
        pedestal = p.createVisualShape(
            pybullet.GEOM_CYLINDER, radius=0.12, length=_PEDESTAL, rgbaColor=(0.3, 0.3, 0.33, 1)
        )
        self.pedestal = p.createMultiBody(
            baseMass=0.0, baseVisualShapeIndex=pedestal, basePosition=(0, 0, _PEDESTAL / 2)
        )
        self.arm = p.loadURDF(
            str(data / "kuka_iiwa" / "model.urdf"),
            basePosition=(0, 0, _PEDESTAL),
            useFixedBase=True,
        )
        self._arm_joints = list(range(p.getNumJoints(self.arm)))
        infos = [p.getJointInfo(self.arm, j) for j in self._arm_joints]
        self._lower = [float(i[8]) for i in infos]
        self._upper = [float(i[9]) for i in infos]
        self._ranges = [u - lo for u, lo in zip(self._upper, self._lower, strict=True)]
        # No contacts at all (see the module docstring).
        for body in range(p.getNumBodies()):
            uid = p.getBodyUniqueId(body)
            for link in range(-1, p.getNumJoints(uid)):
                p.setCollisionFilterGroupMask(uid, link, 0, 0)
        # The kinematic twin the inverse kinematics is solved on (see ``_ik``).
        with _c_output_silenced():
            self._twin = BulletClient(connection_mode=pybullet.DIRECT)
        self._twin_arm = self._twin.loadURDF(
            str(data / "kuka_iiwa" / "model.urdf"),
            basePosition=(0, 0, _PEDESTAL),
            useFixedBase=True,
        )
        self._attached: dict[str, _Attached] = {}
        #: Where a held object belongs (its entry of ``_attached`` before it was taken).
        self._slots: dict[str, _Attached] = {}
        self._home_arm()

    def _parking(self, obj: str) -> Vec3:
        # Objects not in this trial's room wait under the floor, out of every camera's view.
        return (0.0, 2.0 + 0.3 * self.task.object_names.index(obj), -5.0)

    # -- state queries ----------------------------------------------------------------------
    def joint_states(self) -> np.ndarray:
        """Positions and velocities of every joint (arm, drawers, doors), one row each."""
        rows = []
        for body in [self.arm, *(pl.body for pl in self.places.values())]:
            for j in range(self._p.getNumJoints(body)):
                pos, vel, *_ = self._p.getJointState(body, j)
                rows.append((pos, vel))
        return np.asarray(rows, dtype=float)

    def joint_value(self, location: str) -> float:
        """How far a drawer is out (m) or a door is open (rad)."""
        self._check_closable("joint_value", location)
        place = self.places[location]
        assert place.joint is not None
        return float(self._p.getJointState(place.body, place.joint)[0])

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The end effector's position and rotation matrix (its z axis points out of the
        flange: the pointing direction)."""
        st = self._p.getLinkState(self.arm, _EE_LINK, computeForwardKinematics=True)
        rot = np.asarray(self._p.getMatrixFromQuaternion(st[5]), dtype=float).reshape(3, 3)
        return np.asarray(st[4], dtype=float), rot

    def object_position(self, obj: str) -> np.ndarray:
        self._check_placed("object_position", obj)
        return np.asarray(self._p.getBasePositionAndOrientation(self.objects[obj])[0])

    def location_frame(self, location: str) -> tuple[np.ndarray, np.ndarray]:
        """The location's position (its storage centre) and its unit vector away from the
        robot."""
        self._check_location("location_frame", location)
        place = self.places[location]
        return place.position.copy(), place.forward

    def inside(self, obj: str, location: str, margin: float = 0.02) -> bool:
        """Whether ``obj`` is within ``location``'s storage space (a drawer's space moves
        with the drawer)."""
        pos = self.object_position(obj)
        self._check_location("inside", location)
        place = self.places[location]
        origin = place.position
        if place.carrier >= 0:  # the drawer's frame: the storage centre, moved with it
            st = self._p.getLinkState(place.body, place.carrier, computeForwardKinematics=True)
            origin = np.asarray(st[4])
        local = pos - origin
        c, s = math.cos(-place.yaw), math.sin(-place.yaw)
        x, y = c * local[0] - s * local[1], s * local[0] + c * local[1]
        d = place.dims
        bottom = place.surface_z
        return (
            abs(x) <= d.depth / 2 + margin
            and abs(y) <= d.width / 2 + margin
            and bottom - margin <= local[2] <= bottom + max(d.height, 0.15) + margin
        )

    # -- rendering --------------------------------------------------------------------------
    def render_hand_camera(self) -> np.ndarray:
        """The hand (display) camera's ``(H, W, 3)`` image: what the robot's screen shows."""
        pos, rot = self.ee_pose()
        eye = pos + rot[:, 2] * _CAMERA_OFFSET
        target = pos + rot[:, 2] * 0.3
        return self._render(eye, target, up=rot[:, 1], fov=60.0, near=0.01)

    def render_scene(self) -> np.ndarray:
        """A view of the room from behind and above the robot."""
        positions = np.asarray([pl.position for pl in self.places.values()])
        target = positions.mean(axis=0)
        spread = float(np.max(np.linalg.norm(positions[:, :2] - target[:2], axis=1)))
        target[2] *= 0.6
        # far enough back to take in the whole room (about 2 m from the study room)
        eye = target + np.array([-1.1, -0.9, 1.4]) * max(1.0, spread / 0.6)
        return self._render(eye, target, up=np.array([0.0, 0.0, 1.0]), fov=60.0)

    def save_png(self, rgb: np.ndarray, name: str) -> Path:
        """Write ``rgb`` to ``image_dir/name`` atomically; the path."""
        path = self.image_dir / name
        data = png_bytes(rgb)
        atomic_write(path, lambda f: f.write(data))
        return path

    def _render(
        self, eye: np.ndarray, target: np.ndarray, *, up: np.ndarray, fov: float, near: float = 0.05
    ) -> np.ndarray:
        w, h = self.cfg.image_width, self.cfg.image_height
        view = self._p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist())
        proj = self._p.computeProjectionMatrixFOV(fov, w / h, near, 6.0)
        _, _, rgba, _, _ = self._p.getCameraImage(
            w,
            h,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pybullet.ER_TINY_RENDERER,
            lightDirection=(-0.4, -0.3, 1.0),
            shadow=0,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()

    # -- simulation -------------------------------------------------------------------------
    def _arm_q(self) -> list[float]:
        return [float(s[0]) for s in self._p.getJointStates(self.arm, self._arm_joints)]

    def _home_arm(self) -> None:
        for j, q in zip(self._arm_joints, _HOME, strict=True):
            self._p.resetJointState(self.arm, j, q, 0.0)
        self._drive_arm(list(_HOME))

    def _drive_arm(self, q: Sequence[float]) -> None:
        n = len(self._arm_joints)
        self._p.setJointMotorControlArray(
            self.arm,
            self._arm_joints,
            pybullet.POSITION_CONTROL,
            targetPositions=list(q),
            targetVelocities=[0.0] * n,
            forces=[_ARM_FORCE] * n,
            positionGains=[0.3] * n,
            velocityGains=[1.0] * n,
        )

    def _ik(self, pos: np.ndarray, orn: Quat) -> list[float]:
        """Joint angles that put the end effector at (pos, orn), or as near as the arm gets.

        Solved on a kinematic twin of the arm in its own client, so the solver can be
        iterated from several starts (the arm's current pose, home) without touching the
        simulated arm: pybullet's single call stops short when it starts far away. When the
        orientation cannot be kept within 1 cm of ``pos``, the hand's orientation is let go
        (position only: a hand on a handle close to the base).
        """
        starts = [self._arm_q(), list(_HOME)]
        best = self._solve(pos, orn, starts, 8)
        if best[0] > 0.01:
            loose = self._solve(pos, None, starts, 8)
            if loose[0] < best[0] - 0.005:
                best = loose
        return best[1]

    def _solve(
        self, pos: np.ndarray, orn: Quat | None, starts: list[list[float]], rounds: int
    ) -> tuple[float, list[float]]:
        """Iterate pybullet's IK on the twin from each start: first the plain solver (it
        converges tightly; its result is clipped to the joint limits), then the null-space
        solver (pulled toward home; it copes with targets near the limits). The position
        error and joints of the best result (0.1 m of error per radian of orientation)."""
        t, arm = self._twin, self._twin_arm
        lower, upper = np.asarray(self._lower), np.asarray(self._upper)
        null_space = {
            "lowerLimits": self._lower,
            "upperLimits": self._upper,
            "jointRanges": self._ranges,
            "restPoses": list(_HOME),
        }
        target = (arm, _EE_LINK, pos.tolist(), *(() if orn is None else (orn,)))
        best: tuple[float, float, list[float]] | None = None
        for start in starts:
            for extra in ({}, null_space):
                q = list(start)
                for _ in range(rounds + 1):
                    for j, qj in zip(self._arm_joints, q, strict=True):
                        t.resetJointState(arm, j, qj)
                    st = t.getLinkState(arm, _EE_LINK, computeForwardKinematics=True)
                    err = float(np.linalg.norm(np.asarray(st[4]) - pos))
                    angle = 0.0
                    if orn is not None:
                        dq = t.getDifferenceQuaternion(st[5], orn)
                        angle = 2 * math.acos(min(1.0, abs(dq[3])))
                    score = err + 0.1 * angle
                    if best is None or score < best[1] - 1e-9:
                        best = (err, score, q)
                    if err < 1e-4 and angle < 1e-3:
                        break
                    raw = t.calculateInverseKinematics(
                        *target, maxNumIterations=100, residualThreshold=1e-7, **extra
                    )
                    q = np.clip(np.asarray(raw[: len(q)]), lower, upper).tolist()
                if best[1] < 1e-3:
                    return best[0], best[2]
        assert best is not None
        return best[0], best[2]

    def _step(self) -> None:
        self._p.stepSimulation()
        self._sync_attached()

    def _sync_attached(self) -> None:
        for name, att in self._attached.items():
            if att.link == -1 and att.body != self.arm:
                continue  # riding on a static body: nothing moves it
            st = self._p.getLinkState(att.body, att.link, computeForwardKinematics=True)
            if att.body == self.arm:  # held upright in the hand
                rot = np.asarray(self._p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
                pos = np.asarray(st[4]) + rot @ np.asarray(att.offset)
                orn: Quat = (0.0, 0.0, 0.0, 1.0)
            else:
                pos_t, orn = self._p.multiplyTransforms(st[4], st[5], att.offset, (0, 0, 0, 1))
                pos = np.asarray(pos_t)
            self._p.resetBasePositionAndOrientation(self.objects[name], pos.tolist(), orn)

    def _move_arm(self, pos: np.ndarray, orn: Quat, steps: int | None = None) -> float:
        """Move the end effector to (pos, orn) along a smooth joint trajectory; the distance
        left to ``pos`` at the end.

        A long swing takes more steps (up to twice the motion's), so no joint is asked to
        move faster than ``_MAX_JOINT_SPEED`` on average.
        """
        steps = steps or self.cfg.steps_per_motion
        q0, q1 = np.asarray(self._arm_q()), np.asarray(self._ik(pos, orn))
        needed = float(np.max(np.abs(q1 - q0))) / _MAX_JOINT_SPEED / _TIME_STEP / 0.8
        steps = max(steps, min(math.ceil(needed), 2 * self.cfg.steps_per_motion))
        travel = max(1, int(steps * 0.8))
        for i in range(steps):
            s = _smooth((i + 1) / travel)
            self._drive_arm((q0 + (q1 - q0) * s).tolist())
            self._step()
        return self._ee_error(pos)

    def _ee_error(self, pos: np.ndarray) -> float:
        err = float(np.linalg.norm(self.ee_pose()[0] - pos))
        if err > _REACH_WARN:
            log.warning(
                "end effector %.3f m from its target %s: out of the arm's reach",
                err,
                np.round(pos, 3).tolist(),
            )
        return err

    # -- poses ------------------------------------------------------------------------------
    def _handle_pose(self, place: _Place, value: float | None = None) -> tuple[np.ndarray, Quat]:
        """A hand pose on the location's handle with its joint at ``value`` (default: where
        it is now): from above on a drawer, from the front on a door (into the door)."""
        assert place.joint is not None
        if value is None:
            value = float(self._p.getJointState(place.body, place.joint)[0])
        c, s = math.cos(place.yaw), math.sin(place.yaw)
        r_yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        origin = np.asarray(place.joint_origin)
        if place.kind is LocationKind.drawer:
            link_pos = place.position + r_yaw @ (origin + np.array([-value, 0.0, 0.0]))
            handle = link_pos + r_yaw @ np.asarray(place.handle)
            z = np.array([0.0, 0.0, -1.0])
            return handle - z * (_GRIP - 0.03), _quat_pointing(z, place.forward)
        cv, sv = math.cos(-value), math.sin(-value)  # the hinge's axis is the body's -z
        rot = r_yaw @ np.array([[cv, -sv, 0.0], [sv, cv, 0.0], [0.0, 0.0, 1.0]])
        handle = place.position + r_yaw @ origin + rot @ np.asarray(place.handle)
        z = rot[:, 0]  # the door's inward normal
        return handle - z * (_GRIP - 0.03), _quat_pointing(z)

    def _plan_follow(self, place: _Place, start: float, target: float) -> np.ndarray:
        """Arm joint waypoints that keep the hand on the handle while the joint goes from
        ``start`` to ``target``, solved on the twin by continuation (each waypoint from the
        previous one, so the arm never jumps to another solution branch)."""
        q = self._arm_q()
        plan = [q]
        for k in range(1, _FOLLOW_WAYPOINTS + 1):
            pos, orn = self._handle_pose(place, start + (target - start) * k / _FOLLOW_WAYPOINTS)
            err, q = self._solve(pos, orn, [q], 8)
            if err > 0.01:  # keep the hand on the handle, let its orientation go
                loose_err, loose_q = self._solve(pos, None, [q], 8)
                if loose_err < err - 0.005:
                    q = loose_q
            plan.append(q)
        return np.asarray(plan)

    def _slot_world(self, obj: str) -> np.ndarray:
        att = self._attached[obj]
        if att.link == -1:
            pos, orn = self._p.getBasePositionAndOrientation(att.body)
        else:
            st = self._p.getLinkState(att.body, att.link, computeForwardKinematics=True)
            pos, orn = st[4], st[5]
        world, _ = self._p.multiplyTransforms(pos, orn, att.offset, (0, 0, 0, 1))
        return np.asarray(world)

    def _grasp_poses(self, obj: str, where: np.ndarray, place: _Place) -> tuple:
        """(pre-grasp position, grasp position, orientation) to take ``obj`` at ``where``."""
        reach = _GRIP + self.shapes[obj].extent
        if place.kind in _TOP_ACCESS:
            z = np.array([0.0, 0.0, -1.0])
            orn = _quat_pointing(z, place.forward)
        else:  # through the front, the hand tilted down so the wrist stays clear of the base
            z = place.forward * math.cos(_FRONT_TILT) - np.array([0.0, 0.0, math.sin(_FRONT_TILT)])
            orn = _quat_pointing(z)
        grasp = where - z * reach
        return grasp - z * 0.12, grasp, orn

    def _show_pose(self) -> tuple[np.ndarray, Quat]:
        z = _unit(np.array([1.0, 0.0, -0.35]))
        return np.array([0.50, 0.0, 0.80]), _quat_pointing(z)

    def _hold_up_pose(self) -> tuple[np.ndarray, Quat]:
        z = _unit(np.array([0.45, 0.0, 1.0]))
        return np.array([0.40, 0.0, 1.05]), _quat_pointing(z, np.array([0.0, 1.0, 0.0]))

    def _hold(self, obj: str) -> None:
        self._attached[obj] = _Attached(
            self.arm, _EE_LINK, (0.0, 0.0, _GRIP + self.shapes[obj].extent)
        )

    # -- primitives -------------------------------------------------------------------------
    def _do_reset(self, placement: Mapping[str, str]) -> None:
        p = self._p
        for place in self.places.values():
            if place.joint is not None:
                p.resetJointState(place.body, place.joint, 0.0, 0.0)
                p.setJointMotorControl2(
                    place.body, place.joint, pybullet.POSITION_CONTROL, 0.0, force=_JOINT_FORCE
                )
        self._home_arm()
        self._attached.clear()
        self._slots.clear()
        # Places within a location: a grid from the front, with a little seeded jitter.
        rng = random.Random(self.cfg.seed * 1_000_003 + self.trial)
        for name, place in self.places.items():
            here = self.objects_in(name)
            if not here:
                continue
            pitch = max(self.shapes[o].footprint for o in here) + 0.02
            d = place.dims
            cols = max(1, int((d.width - 0.04) // pitch))
            rows = -(-len(here) // cols)
            row_pitch = min(pitch, (d.depth - 0.04) / max(rows, 1))
            for i, obj in enumerate(here):
                r, c = divmod(i, cols)
                n_row = min(cols, len(here) - r * cols)
                y = (c - (n_row - 1) / 2) * pitch + rng.uniform(-0.008, 0.008)
                x = -d.depth / 2 + 0.02 + row_pitch * (r + 0.5) + rng.uniform(-0.008, 0.008)
                z = place.surface_z + self.shapes[obj].half_height + 0.002
                self._attached[obj] = _Attached(place.body, place.carrier, (x, y, z))
        for obj, body in self.objects.items():
            if obj in self._attached:
                continue
            p.resetBasePositionAndOrientation(body, self._parking(obj), (0, 0, 0, 1))
        for obj in self._attached:
            pos = self._slot_world(obj)
            p.resetBasePositionAndOrientation(self.objects[obj], pos.tolist(), (0, 0, 0, 1))

    def _point_pose(self, target: np.ndarray) -> tuple[np.ndarray, Quat]:
        d = _unit(target - _SHOULDER)
        return _SHOULDER + d * 0.55, _quat_pointing(d)

    def _do_point(self, location: str) -> MotionResult:
        pos, orn = self._point_pose(self.places[location].position)
        return MotionResult(ee_error=self._move_arm(pos, orn))

    def _do_touch(self, location: str) -> MotionResult:
        place = self.places[location]
        spot = place.position + place.forward * (-place.dims.depth / 2 + 0.05)
        spot[2] += place.surface_z
        z = np.array([0.0, 0.0, -1.0])
        orn = _quat_pointing(z, place.forward)
        above = spot - z * (_GRIP + 0.05)
        self._move_arm(above, orn)
        err = self._move_arm(spot - z * (_GRIP - 0.04), orn, self.cfg.steps_per_motion // 2)
        return MotionResult(ee_error=err)

    def _do_open(self, location: str) -> MotionResult:
        return self._operate(self.places[location], opening=True)

    def _do_close(self, location: str) -> MotionResult:
        return self._operate(self.places[location], opening=False)

    def _operate(self, place: _Place, *, opening: bool) -> MotionResult:
        """Go to the handle, then drive the joint along a scripted trajectory while the hand
        follows the handle (planned first); then the arm draws back to point at it."""
        assert place.joint is not None
        steps = self.cfg.steps_per_motion
        pos, orn = self._handle_pose(place)
        errors = [self._move_arm(pos, orn)]
        start = float(self._p.getJointState(place.body, place.joint)[0])
        target = place.open_value if opening else 0.0
        plan = self._plan_follow(place, start, target)
        travel = max(1, int(steps * 0.8))
        for i in range(steps):
            s = _smooth((i + 1) / travel)
            self._p.setJointMotorControl2(
                place.body,
                place.joint,
                pybullet.POSITION_CONTROL,
                targetPosition=start + (target - start) * s,
                force=_JOINT_FORCE,
                positionGain=0.3,
            )
            k = s * _FOLLOW_WAYPOINTS
            k0 = min(int(k), _FOLLOW_WAYPOINTS - 1)
            self._drive_arm((plan[k0] + (plan[k0 + 1] - plan[k0]) * (k - k0)).tolist())
            self._step()
        errors.append(float(np.linalg.norm(self.ee_pose()[0] - self._handle_pose(place)[0])))
        back, born = self._point_pose(place.position)
        self._move_arm(back, born, steps // 2)
        return MotionResult(ee_error=max(errors))

    def _do_hold_up(self, obj: str, location: str) -> MotionResult:
        errors, taken = self._pick(obj, location)
        if not taken:
            return self._missed(obj, location, errors[-1])
        pos, orn = self._hold_up_pose()
        errors.append(self._move_arm(pos, orn))
        return MotionResult(ee_error=max(errors))

    def _do_take_out_show(self, obj: str, location: str) -> MotionResult:
        errors, taken = self._pick(obj, location)
        if not taken:
            return self._missed(obj, location, errors[-1])
        pos, orn = self._show_pose()
        errors.append(self._move_arm(pos, orn))
        rgb = self.render_hand_camera()
        self._images += 1
        path = self.save_png(rgb, f"trial{self.trial:03d}_{self._images:03d}_{obj}.png")
        return MotionResult(ee_error=max(errors), image=path)

    def _missed(self, obj: str, location: str, err: float) -> MotionResult:
        pos, orn = self._point_pose(self.places[location].position)
        self._move_arm(pos, orn, self.cfg.steps_per_motion // 2)
        note = f"{obj} out of reach ({err:.2f} m short): not taken"
        log.warning("%s in %s is out of the arm's reach (%.2f m short)", obj, location, err)
        return MotionResult(ee_error=err, note=note, taken=False)

    def _pick(self, obj: str, location: str) -> tuple[list[float], bool]:
        """Reach into ``location``, take ``obj`` and lift it clear; the reach errors and
        whether it was taken (not when the hand could not get to it: the object stays)."""
        if self.held == obj:
            return [], True
        place = self.places[location]
        where = self._slot_world(obj)
        pre, grasp, orn = self._grasp_poses(obj, where, place)
        half = self.cfg.steps_per_motion // 2
        errors = [self._move_arm(pre, orn), self._move_arm(grasp, orn, half)]
        if errors[-1] > _REACH_WARN:
            return errors, False
        self._slots[obj] = self._attached[obj]
        self._hold(obj)
        errors.append(self._move_arm(pre, orn, half))
        return errors, True

    def _do_put_back(self, obj: str, location: str) -> MotionResult:
        place = self.places[location]
        slot = self._slots.pop(obj)
        self._attached[obj] = slot
        where = self._slot_world(obj)
        self._hold(obj)
        pre, grasp, orn = self._grasp_poses(obj, where, place)
        half = self.cfg.steps_per_motion // 2
        errors = [self._move_arm(pre, orn), self._move_arm(grasp, orn, half)]
        self._attached[obj] = slot
        self._sync_attached()
        self._p.resetBasePositionAndOrientation(self.objects[obj], where.tolist(), (0, 0, 0, 1))
        errors.append(self._move_arm(pre, orn, half))
        return MotionResult(ee_error=max(errors))

    def _do_shutdown(self) -> None:
        for client in (getattr(self, "_twin", None), self._p):
            if client is None or client._client < 0:
                continue
            with contextlib.suppress(pybullet.error):  # the server went away already
                client.disconnect()
            client._client = -1
        self._tmp.cleanup()
