"""Robot backends: the physical part of HEL's moves (paper §5.1).

"The robot can point by adjusting its arm to predetermined positions near the target area. The
robot can open a drawer based on a pre-programmed trajectory for haptic interactions. The
robot's display screen can show an image captured by its built-in hand camera, mimicking the
action of visibly presenting an object to the user."

A :class:`RobotBackend` has the primitives :meth:`~RobotBackend.point`, ``open``, ``close``,
``touch``, ``hold_up`` and ``take_out_show``, and :meth:`~RobotBackend.execute`, which maps a HEL
move to them through the task's HEL action table (an action's ``pointing`` and ``ho`` fields):

* ``verify_l``: point at the location, then open it (a drawer, cabinet or fridge) or touch it
  (an open surface);
* ``verify_o``: take an object of the believed type out of the location (opening it first) and
  show it; the shown object's hand-camera image is the record's PNG;
* ``verify_ot``: hold up an object of the believed type;
* speech-only actions (requests, acknowledge, affirm, negate, none): nothing physical.

The base class validates every name against the task, tracks what is open and what the arm
holds (an object held or shown is put back before the next physical action), and keeps the list
of what was done. Backends: ``none`` (:class:`LoggingRobot`, logs what it would do) and
``pybullet`` (:class:`findrl.execution.pybullet_robot.PybulletRobot`, a simulated room).

Example::

    >>> from findrl.task import load_task
    >>> robot = make_robot(load_task("find_study"), RobotConfig(backend="none"))
    >>> robot.reset({"red_cup": "drawer", "green_ball": "shelf"})
    >>> [a.motion.value for a in robot.execute("verify_l", l="drawer").physical]
    ['point', 'open']
    >>> robot.close()
"""

from __future__ import annotations

import enum
import logging
import random
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from findrl.task import CLOSED_KINDS, FindTask, HoAction, LocationKind

__all__ = [
    "ExecutionRecord",
    "LoggingRobot",
    "Motion",
    "MotionResult",
    "PhysicalAction",
    "RobotBackend",
    "RobotBackendKind",
    "RobotConfig",
    "make_robot",
]

log = logging.getLogger(__name__)


class RobotBackendKind(enum.StrEnum):
    """Which robot carries out the moves (the ``robot`` config group)."""

    none = "none"
    pybullet = "pybullet"


class Motion(enum.StrEnum):
    """A physical primitive of the robot."""

    point = "point"
    touch = "touch"
    open = "open"
    close = "close"
    hold_up = "hold_up"
    take_out_show = "take_out_show"
    #: The arm returns a held object to its place (before its next motion).
    put_back = "put_back"


@dataclass
class RobotConfig:
    """The robot backend and its simulation knobs.

    ``image_dir`` is where shown objects' hand-camera PNGs go (relative paths are resolved
    against the working directory when the robot is made: Hydra's run folder).
    """

    backend: RobotBackendKind = RobotBackendKind.none
    image_dir: str = "robot_images"
    image_width: int = 320
    image_height: int = 240
    #: Open a pybullet GUI window instead of the headless DIRECT mode.
    gui: bool = False
    #: Simulation steps (at 240 Hz) of one arm or joint motion.
    steps_per_motion: int = 120
    #: Seeds the choice of an object of a type (``verify_ot``) and the objects' places.
    seed: int = 0

    def __post_init__(self) -> None:
        try:
            self.backend = RobotBackendKind(self.backend)
        except ValueError:
            allowed = ", ".join(k.value for k in RobotBackendKind)
            raise ValueError(f"robot.backend = {self.backend!r}: allowed: {allowed}") from None
        for name, low, high in (
            ("image_width", 16, 4096),
            ("image_height", 16, 4096),
            ("steps_per_motion", 8, 100_000),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(
                    f"robot.{name} = {value!r}: expected an integer from {low} to {high}"
                )
        if not isinstance(self.gui, bool):
            raise ValueError(f"robot.gui = {self.gui!r}: expected true or false")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"robot.seed = {self.seed!r}: expected an integer")
        if not isinstance(self.image_dir, str | Path) or not str(self.image_dir).strip():
            raise ValueError(f"robot.image_dir = {self.image_dir!r}: expected a folder path")


@dataclass(frozen=True)
class MotionResult:
    """What a backend reports about one primitive it carried out."""

    #: Distance (metres) between the end effector and the motion's final target when it
    #: ended; ``None`` for a backend without an arm.
    ee_error: float | None = None
    image: Path | None = None
    note: str = ""
    #: The object was taken in hand (hold_up, take_out_show); ``False``: it was out of reach.
    taken: bool = True


@dataclass(frozen=True)
class PhysicalAction:
    """One primitive the robot carried out."""

    motion: Motion
    #: A location (point, touch, open, close) or an object (hold_up, take_out_show, put_back).
    target: str
    #: Where the object came from (hold_up, take_out_show, put_back).
    location: str | None = None
    image: Path | None = None
    ee_error: float | None = None
    note: str = ""

    def describe(self) -> str:
        """One line for a log or a session transcript: "take_out_show red_cup from drawer"."""
        text = f"{self.motion.value} {self.target}"
        if self.location is not None:
            text += f" {'to' if self.motion is Motion.put_back else 'from'} {self.location}"
        if self.image is not None:
            text += f" (image {self.image.name})"
        return f"{text} ({self.note})" if self.note else text


@dataclass(frozen=True)
class ExecutionRecord:
    """What :meth:`RobotBackend.execute` did for one HEL move."""

    action: str
    physical: tuple[PhysicalAction, ...] = ()

    @property
    def image(self) -> Path | None:
        """The last hand-camera image of the move (``verify_o``), if any."""
        return next((a.image for a in reversed(self.physical) if a.image is not None), None)

    def describe(self) -> list[str]:
        return [a.describe() for a in self.physical]


class RobotBackend(ABC):
    """A robot that does the physical part of HEL's moves in one task's room.

    Subclasses implement the ``_do_*`` primitives; the public methods validate names, keep
    the open locations and the held object, and record each :class:`PhysicalAction` in
    :attr:`performed` (cleared by :meth:`reset`).
    """

    def __init__(self, task: FindTask, cfg: RobotConfig) -> None:
        self.task = task
        self.cfg = cfg
        self.placement: dict[str, str] = {}
        self.opened: set[str] = set()
        #: The object in the robot's hand (held up or shown), put back before the next motion.
        self.held: str | None = None
        self.performed: list[PhysicalAction] = []
        self.trial = -1
        self._rng = random.Random(cfg.seed)
        self._closed = False

    # -- the backend's primitives -------------------------------------------------------------
    @abstractmethod
    def _do_reset(self, placement: Mapping[str, str]) -> None: ...

    @abstractmethod
    def _do_point(self, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_touch(self, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_open(self, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_close(self, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_hold_up(self, obj: str, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_take_out_show(self, obj: str, location: str) -> MotionResult: ...

    @abstractmethod
    def _do_put_back(self, obj: str, location: str) -> MotionResult: ...

    def _do_shutdown(self) -> None:  # noqa: B027 - a backend without resources needs nothing
        """Release the backend's resources (a simulation, a connection)."""

    # -- public primitives ------------------------------------------------------------------
    def reset(self, placement: Mapping[str, str]) -> None:
        """Start a trial: ``placement`` maps each object in the room to its location.

        Objects the mapping leaves out are not in the room. Everything is closed, the hand
        is empty and :attr:`performed` is cleared.

        Raises:
            ValueError: naming the entry, for an unknown object or location.
        """
        self._check_open_backend()
        if not isinstance(placement, Mapping):
            raise ValueError(f"placement = {placement!r}: expected a mapping object -> location")
        for obj, loc in placement.items():
            if not self.task.has("object", obj):
                raise ValueError(
                    f"placement[{obj!r}]: unknown object {obj!r} in task '{self.task.name}'; "
                    f"allowed: {', '.join(self.task.object_names)}"
                )
            if not isinstance(loc, str) or not self.task.has("location", loc):
                raise ValueError(
                    f"placement[{obj!r}] = {loc!r}: unknown location in task "
                    f"'{self.task.name}'; allowed: {', '.join(self.task.location_names)}"
                )
        self.placement = dict(placement)
        self.opened.clear()
        self.held = None
        self.performed.clear()
        self.trial += 1
        self._do_reset(self.placement)
        log.info("robot reset: trial %d, placement %s", self.trial, self.placement)

    def point(self, location: str) -> PhysicalAction:
        """Point the arm at ``location``."""
        self._check_location("point", location)
        self._release()
        return self._record(Motion.point, location, self._do_point(location))

    def touch(self, location: str) -> PhysicalAction:
        """Touch ``location`` (the haptic check of an open surface)."""
        self._check_location("touch", location)
        self._release()
        return self._record(Motion.touch, location, self._do_touch(location))

    def open(self, location: str) -> PhysicalAction:
        """Open a drawer, cabinet or fridge (the arm goes to its handle first)."""
        self._check_closable("open", location)
        self._release()
        if location in self.opened:
            return self._record(Motion.open, location, MotionResult(note="already open"))
        result = self._do_open(location)
        self.opened.add(location)
        return self._record(Motion.open, location, result)

    def close(self, location: str | None = None) -> PhysicalAction | None:
        """``close(location)`` shuts a drawer, cabinet or fridge; ``close()`` (no location)
        shuts the backend down (same as :meth:`shutdown`)."""
        if location is None:
            self.shutdown()
            return None
        self._check_closable("close", location)
        self._release()
        if location not in self.opened:
            return self._record(Motion.close, location, MotionResult(note="already closed"))
        result = self._do_close(location)
        self.opened.discard(location)
        return self._record(Motion.close, location, result)

    def hold_up(self, obj: str) -> PhysicalAction:
        """Take ``obj`` from its place (opening its location if closed) and hold it up."""
        location = self._check_placed("hold_up", obj)
        if self.held == obj:
            return self._record(
                Motion.hold_up, obj, self._do_hold_up(obj, location), location=location
            )
        self._release()
        self._open_for(location)
        result = self._do_hold_up(obj, location)
        self.held = obj if result.taken else None
        return self._record(Motion.hold_up, obj, result, location=location)

    def take_out_show(self, obj: str, location: str) -> Path | None:
        """Take ``obj`` out of ``location`` (opening it first) and show it; the hand-camera
        image (PNG) of the shown object, or ``None`` for a backend without a camera or when
        the object is out of the arm's reach (the record's note says so).

        Raises:
            ValueError: when ``obj`` is not in ``location`` in this trial's placement.
        """
        self._check_location("take_out_show", location)
        where = self._check_placed("take_out_show", obj)
        if where != location:
            raise ValueError(
                f"take_out_show: object {obj!r} is in {where!r} in this trial, not in "
                f"{location!r}; objects in {location!r}: "
                f"{', '.join(self.objects_in(location)) or 'none'}"
            )
        if self.held != obj:
            self._release()
            self._open_for(location)
        result = self._do_take_out_show(obj, location)
        self.held = obj if result.taken else None
        return self._record(Motion.take_out_show, obj, result, location=location).image

    def shutdown(self) -> None:
        """Release the backend (idempotent)."""
        if not self._closed:
            self._closed = True
            self._do_shutdown()

    def __enter__(self) -> RobotBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    # -- HEL moves --------------------------------------------------------------------------
    def execute(
        self,
        action: str,
        *,
        ot: str | None = None,
        l: str | None = None,
        o: str | None = None,
    ) -> ExecutionRecord:
        """Carry out the physical part of HEL's ``action`` as the task's action table says.

        Args:
            ot: HEL's believed object type: an object name or a kind name.
            l: HEL's believed location.
            o: the object to hold up or show (chosen from ``ot`` and the room when omitted).

        Raises:
            KeyError: for an action the task does not have (the message lists them).
            ValueError: naming the slot, when a slot the action needs is missing, or a name
                that is not in the task.
        """
        spec = self.task.hel_action(action)
        self._check_open_backend()
        if ot is not None and not (self.task.has("object", ot) or self.task.has("kind", ot)):
            allowed = (*self.task.object_names, *(k.name for k in self.task.object_kinds))
            raise ValueError(
                f"execute {action!r}: slot 'ot' = {ot!r} is not in task '{self.task.name}'; "
                f"allowed: {', '.join(allowed)}"
            )
        if l is not None:
            self._check_location(f"execute {action!r}", l)
        if o is not None and not self.task.has("object", o):
            raise ValueError(
                f"execute {action!r}: slot 'o' = {o!r} is not in task '{self.task.name}'; "
                f"allowed: {', '.join(self.task.object_names)}"
            )
        start = len(self.performed)
        if spec.pointing is not None:
            target = self._need(action, "l", l) if spec.pointing == "location" else None
            if target is None:  # pointing at an object: at the place where it is
                target = self.placement.get(self._need(action, "o", o))
            if target is not None:
                self.point(target)
        if spec.ho is HoAction.open or spec.ho is HoAction.touch:
            loc = self._need(action, "l", l) if spec.ho_target == "location" else None
            if loc is None:
                loc = self._check_placed(action, self._need(action, "o", o))
            closable = self.task.location(loc).kind in CLOSED_KINDS
            if spec.ho is HoAction.open and closable:
                self.open(loc)
            else:
                self.touch(loc)
        elif spec.ho is HoAction.hold_up:
            obj = o if o is not None else self._exemplar(action, self._need(action, "ot", ot))
            if obj is not None:
                self.hold_up(obj)
        elif spec.ho is HoAction.take_out_show:
            loc = self._need(action, "l", l)
            obj = o if o is not None else self._take_out_choice(loc, ot)
            if obj is not None:
                self.take_out_show(obj, loc)
            else:  # nothing there: the robot opens (or points at) the location and finds so
                log.info("%s: nothing in %s to take out", action, loc)
                closable = self.task.location(loc).kind in CLOSED_KINDS
                self.open(loc) if closable else self.point(loc)
        return ExecutionRecord(action, tuple(self.performed[start:]))

    # -- queries ----------------------------------------------------------------------------
    def objects_in(self, location: str) -> tuple[str, ...]:
        """The objects placed in ``location`` this trial, in the task's order."""
        return tuple(o for o in self.task.object_names if self.placement.get(o) == location)

    # -- helpers ----------------------------------------------------------------------------
    def _record(
        self, motion: Motion, target: str, result: MotionResult, *, location: str | None = None
    ) -> PhysicalAction:
        act = PhysicalAction(
            motion=motion,
            target=target,
            location=location,
            image=result.image,
            ee_error=result.ee_error,
            note=result.note,
        )
        self.performed.append(act)
        log.info("robot %s", act.describe())
        return act

    def _release(self) -> None:
        if self.held is not None:
            obj, self.held = self.held, None
            loc = self.placement[obj]
            self._record(Motion.put_back, obj, self._do_put_back(obj, loc), location=loc)

    def _open_for(self, location: str) -> None:
        if self.task.location(location).kind in CLOSED_KINDS and location not in self.opened:
            self.open(location)

    def _exemplar(self, action: str, ot: str) -> str | None:
        """The object to hold up for type ``ot``: the held one or ``ot`` itself if it fits,
        else one of its kind, preferring objects on open surfaces (seeded choice)."""
        kind = self.task.kind_of(ot)
        if ot in self.placement:
            return ot
        if self.held is not None and self.task.object(self.held).kind == kind:
            return self.held
        same = [x for x in self.task.object_names if x in self.placement and _kind(self, x) == kind]
        if not same:
            log.warning("%s: no %s in the room to hold up; nothing physical done", action, kind)
            return None
        visible = [x for x in same if self._kind_at(x) not in CLOSED_KINDS]
        pool = visible or same
        return pool[self._rng.randrange(len(pool))]

    def _take_out_choice(self, location: str, ot: str | None) -> str | None:
        """The object taken out of ``location`` for type ``ot`` (as the corpus' helpers do):
        ``ot`` itself, else one of its kind not yet shown, else any not yet shown."""
        here = list(self.objects_in(location))
        if not here:
            return None
        shown = {
            a.target for a in self.performed if a.motion is Motion.take_out_show and a.location
        }
        kind = None
        if ot is not None:
            kind = self.task.kind_of(ot)
        same = [x for x in here if _kind(self, x) == kind]
        for pool in (
            [x for x in here if x == ot],
            [x for x in same if x not in shown],
            same,
            [x for x in here if x not in shown],
            here,
        ):
            if pool:
                return pool[0]
        return None  # unreachable: ``here`` is not empty

    def _kind_at(self, obj: str) -> LocationKind:
        return self.task.location(self.placement[obj]).kind

    def _need(self, action: str, slot: str, value: str | None) -> str:
        if value is None:
            raise ValueError(
                f"execute {action!r}: missing slot {slot!r}: the task's action table has "
                f"{action!r} act on {'a location' if slot == 'l' else 'an object'}"
            )
        return value

    def _check_open_backend(self) -> None:
        if self._closed:
            raise RuntimeError(f"{type(self).__name__}: the robot was shut down")

    def _check_location(self, what: str, location: Any) -> None:
        self._check_open_backend()
        if not isinstance(location, str) or not self.task.has("location", location):
            raise ValueError(
                f"{what}: unknown location {location!r} in task '{self.task.name}'; "
                f"allowed: {', '.join(self.task.location_names)}"
            )

    def _check_closable(self, what: str, location: Any) -> None:
        self._check_location(what, location)
        kind = self.task.location(location).kind
        if kind not in CLOSED_KINDS:
            closable = [x.name for x in self.task.locations if x.kind in CLOSED_KINDS]
            raise ValueError(
                f"{what}: location {location!r} is a {kind.value}, which has no door or "
                f"drawer; locations that open: {', '.join(closable) or 'none'}"
            )

    def _check_placed(self, what: str, obj: Any) -> str:
        self._check_open_backend()
        if not isinstance(obj, str) or not self.task.has("object", obj):
            raise ValueError(
                f"{what}: unknown object {obj!r} in task '{self.task.name}'; "
                f"allowed: {', '.join(self.task.object_names)}"
            )
        if obj not in self.placement:
            raise ValueError(
                f"{what}: object {obj!r} is not in the room this trial; placed: "
                f"{', '.join(self.placement) or 'none (call reset(placement) first)'}"
            )
        return self.placement[obj]


def _kind(robot: RobotBackend, obj: str) -> str:
    return robot.task.object(obj).kind


class LoggingRobot(RobotBackend):
    """Backend ``none``: does nothing physical, logs what it would do and keeps the list of
    performed actions (:attr:`performed`)."""

    def _do_reset(self, placement: Mapping[str, str]) -> None:
        return None  # nothing physical to put back: the base class keeps the placement

    def _do_point(self, location: str) -> MotionResult:
        return MotionResult()

    def _do_touch(self, location: str) -> MotionResult:
        return MotionResult()

    def _do_open(self, location: str) -> MotionResult:
        return MotionResult()

    def _do_close(self, location: str) -> MotionResult:
        return MotionResult()

    def _do_hold_up(self, obj: str, location: str) -> MotionResult:
        return MotionResult()

    def _do_take_out_show(self, obj: str, location: str) -> MotionResult:
        return MotionResult(note="no camera: no image")

    def _do_put_back(self, obj: str, location: str) -> MotionResult:
        return MotionResult()


def make_robot(task: FindTask, cfg: RobotConfig) -> RobotBackend:
    """The backend ``cfg.backend`` names, built for ``task``'s room."""
    if cfg.backend is RobotBackendKind.pybullet:
        from findrl.execution.pybullet_robot import PybulletRobot

        return PybulletRobot(task, cfg)
    return LoggingRobot(task, cfg)
