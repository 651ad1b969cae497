"""Each policy's regret in results.md: a reference optimum of each participant's simulated
MDP minus the policy's mean return.

The reference, per participant (the corpus-trained neural simulator ``corpus`` and each
persona's batched user model, which answers from the true state): the hindsight bound
:func:`~findrl.evaluation.optimum.hindsight_bound`, the perfect-information upper bound of
every HEL policy's expected return from the evaluation's start distribution, estimated on
:data:`EPISODES` seeded episodes with a 95% interval (a few seconds each, about 30 s for the
simulator and the nine personas on 2 loaded cores); pooled: the mean of the held-out
participants'. It is an *upper bound*, not the optimum: the regret it gives is an upper bound
of the true regret. The exact oracle DP (:func:`~findrl.evaluation.optimum.solve`) is
tractable only with ``env.simulator_mode=argmax`` and takes minutes (``bench/optimum.py``).
A run whose errors come from the perception profile has no reference (``n/a``, with the
reason: the relaxation needs the env's own draws).

    refs = references(setup, seed=3, cross=cross)
    regret_markdown(refs, cross)
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from findrl.evaluation.optimum import hindsight_bound
from findrl.participants import Persona, persona
from findrl.participants.config import CORPUS

if TYPE_CHECKING:
    from findrl.evaluation.runner import EvalResult

log = logging.getLogger(__name__)

__all__ = [
    "EPISODES",
    "ReferenceKind",
    "RegretReference",
    "pooled_reference",
    "reference_of",
    "references",
    "references_json",
    "regret_markdown",
]

#: Episodes the reference is estimated on.
EPISODES = 256
#: The key of the table pooled over the held-out participants (findrl.experiment.experiment.POOLED).
POOLED = "pooled"


class ReferenceKind(enum.StrEnum):
    """Which reference a regret is against."""

    hindsight = "oracle bound (hindsight)"  # an upper bound of the optimum
    exact = "exact DP"  # the optimum itself


@dataclass(frozen=True)
class RegretReference:
    """The reference value of one participant's MDP, with its 95% interval."""

    kind: ReferenceKind
    participant: str
    value: float
    ci: tuple[float, float]
    n_episodes: int
    seconds: float
    #: why there is none (then value and ci are NaN)
    missing: str = ""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["kind"] = str(self.kind)
        return d


_CACHE: dict[tuple[int, int, str], RegretReference] = {}


def _participant(setup: Any, name: str) -> Persona | None:
    """The user model results.md evaluated ``name`` with (as ``eval_participants`` picks
    it: the training participant keeps its configured parameters)."""
    if name == setup.participant_name:
        return setup.participant
    return None if name == CORPUS else persona(name)


def reference_of(setup: Any, seed: int, name: str = CORPUS) -> RegretReference:
    """The reference of participant ``name``'s MDP in ``setup`` (an
    :class:`findrl.experiment.Experiment`): the hindsight bound from the evaluation's start
    distribution (``seed``: its episodes and draws); kept per (setup, seed, name), so
    results.md and results.json share one computation. :data:`POOLED`: the mean of the
    held-out participants' references (the pooled return is the mean of theirs: equal
    strata), its interval from theirs."""
    key = (id(setup), seed, name)
    if key in _CACHE:
        return _CACHE[key]
    if key[:2] != next(iter(_CACHE), key)[:2]:
        _CACHE.clear()  # one setup at a time
    run = setup.cfg.trainer
    nan = float("nan")
    missing = ""
    try:
        env = setup.env_with(_participant(setup, name), EPISODES, int(run.eval_max_turns), seed)
        b = hindsight_bound(env, EPISODES, seed)
        kind = ReferenceKind.hindsight
        ref = RegretReference(kind, name, b.mean(), b.ci95(), EPISODES, b.seconds)
        log.info("regret reference of %s: %.3f %s (%.1f s)", name, ref.value, ref.ci, ref.seconds)
    except (TypeError, ValueError) as e:  # an env or reward the relaxation does not cover
        missing = str(e)
        log.info("regret reference of %s: none (%s)", name, e)
    except RuntimeError as e:  # the env's draws changed under the relaxation: say so, go on
        missing = str(e)
        log.warning("regret reference of %s failed: %s", name, e)
    if missing:
        ref = RegretReference(ReferenceKind.hindsight, name, nan, (nan, nan), 0, 0.0, missing)
    _CACHE[key] = ref
    return ref


def pooled_reference(parts: list[RegretReference]) -> RegretReference:
    """The reference of an equal-weight pool of participants: the mean of theirs, with the
    half-widths combined as independent normal ones."""
    nan = float("nan")
    if not parts or any(p.missing for p in parts):
        why = "; ".join(p.missing for p in parts if p.missing) or "no held-out participant"
        return RegretReference(ReferenceKind.hindsight, POOLED, nan, (nan, nan), 0, 0.0, why)
    k = len(parts)
    value = sum(p.value for p in parts) / k
    half = math.sqrt(sum(((p.ci[1] - p.ci[0]) / 2) ** 2 for p in parts)) / k
    n, secs = sum(p.n_episodes for p in parts), sum(p.seconds for p in parts)
    return RegretReference(
        ReferenceKind.hindsight, POOLED, value, (value - half, value + half), n, secs
    )


def references(
    setup: Any, seed: int, cross: Mapping[str, Mapping[str, EvalResult]]
) -> dict[str, RegretReference]:
    """The reference of each participant of ``cross`` (the pooled one from the others')."""
    out = {n: reference_of(setup, seed, n) for n in cross if n != POOLED}
    if POOLED in cross:
        held_out = [r for n, r in out.items() if n != setup.participant_name]
        out[POOLED] = pooled_reference(held_out)
    return out


def references_json(
    setup: Any, seed: int, cross: Mapping[str, Mapping[str, EvalResult]]
) -> dict[str, dict[str, Any]]:
    """:func:`references` for results.json (participant -> the reference's fields)."""
    return {p: r.to_dict() for p, r in references(setup, seed, cross).items()}


def regret_markdown(
    refs: Mapping[str, RegretReference], cross: Mapping[str, Mapping[str, EvalResult]]
) -> str:
    """The regret section of results.md: per participant, its reference, and per policy the
    mean return and ``reference - return``, each ``mean [low, high]``. The regret's interval
    is the reference's upper end minus the return's lower and vice versa (from the two 95%
    intervals: conservative)."""
    lines = [
        "## Regret",
        "",
        f"Reference: the {ReferenceKind.hindsight} of each participant's MDP, "
        "`findrl.evaluation.optimum.hindsight_bound`: the perfect-information relaxation (an "
        "oracle that knows every random draw of the episode in advance), an upper bound of what "
        "any HEL policy can earn there, so each regret is an upper bound of the true one. "
        f"{EPISODES} seeded episodes a participant, 95% normal interval; pooled: the mean of the "
        "held-out participants'. Regret = reference − mean return; its interval combines both "
        "95% intervals.",
        "",
        "| Participant | Reference | Policy | Return | Regret |",
        "|---|---|---|---|---|",
    ]
    for participant, table in cross.items():
        ref = refs.get(participant)
        if ref is None or ref.missing:
            what = "n/a" + (f" ({ref.missing})" if ref is not None else "")
        else:
            what = f"{ref.value:.2f} [{ref.ci[0]:.2f}, {ref.ci[1]:.2f}]"
        for name, r in table.items():
            regret = "n/a"
            if ref is not None and not ref.missing:
                low, high = r.intervals.get("return", (r.avg_return, r.avg_return))
                regret = (
                    f"{ref.value - r.avg_return:.2f} "
                    f"[{ref.ci[0] - high:.2f}, {ref.ci[1] - low:.2f}]"
                )
            lines.append(
                f"| {participant} | {what} | {name} | {r.cell('return', digits=2)} | {regret} |"
            )
    return "\n".join(lines)
