"""Each policy's regret in results.md: the reference optimum of the simulated MDP minus the
policy's mean return.

The reference is the simulator's (the corpus-trained neural user, participant ``corpus``):
:func:`~findrl.evaluation.optimum.hindsight_bound`, the perfect-information (hindsight)
upper bound of every HEL policy's expected return from the evaluation's start distribution,
estimated on :data:`EPISODES` seeded episodes with a 95% interval (a few seconds). It is an
*upper bound*, not the optimum: the regret it gives is an upper bound of the true regret. The
exact oracle DP (:func:`~findrl.evaluation.optimum.solve`) is tractable only with
``env.simulator_mode=argmax`` and takes minutes (``bench/optimum.py``). The personas' user
models have no reference here (``n/a``); neither has a run whose errors come from the
perception profile (the relaxation needs the env's own draws).

    >>> ref = reference_of(setup, seed=3)
    >>> regret_markdown(ref, cross)
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from findrl.evaluation.optimum import hindsight_bound
from findrl.participants.config import CORPUS

if TYPE_CHECKING:
    from findrl.evaluation.evaluate import EvalResult

log = logging.getLogger(__name__)

__all__ = ["EPISODES", "ReferenceKind", "RegretReference", "reference_of", "regret_markdown"]

#: Episodes the reference is estimated on.
EPISODES = 256
#: The participant the reference applies to (the neural user simulator).
SIMULATOR = CORPUS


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


_CACHE: dict[tuple[int, int], RegretReference] = {}


def reference_of(setup: Any, seed: int) -> RegretReference:
    """The reference of ``setup``'s simulator (a :class:`findrl.train.Setup`), from the
    evaluation's start distribution (``seed``: its episodes and draws); kept per (setup,
    seed), so results.md and results.json share one computation."""
    key = (id(setup), seed)
    if key in _CACHE:
        return _CACHE[key]
    run = setup.cfg.trainer
    env = setup.env_with(None, EPISODES, int(run.eval_max_turns), seed)
    nan = float("nan")
    try:
        b = hindsight_bound(env, EPISODES, seed)
        ref = RegretReference(
            ReferenceKind.hindsight, SIMULATOR, b.mean(), b.ci95(), EPISODES, b.seconds
        )
        log.info("regret reference: %.3f %s (%.1f s)", ref.value, ref.ci, ref.seconds)
    except (TypeError, ValueError) as e:  # an env or reward the relaxation does not cover
        ref = RegretReference(
            ReferenceKind.hindsight, SIMULATOR, nan, (nan, nan), 0, 0.0, missing=str(e)
        )
        log.info("regret reference: none (%s)", e)
    except RuntimeError as e:  # the env's draws changed under the relaxation: say so, go on
        ref = RegretReference(
            ReferenceKind.hindsight, SIMULATOR, nan, (nan, nan), 0, 0.0, missing=str(e)
        )
        log.warning("regret reference failed: %s", e)
    _CACHE.clear()  # one setup at a time: keep the memory of one
    _CACHE[key] = ref
    return ref


def regret_markdown(ref: RegretReference, cross: Mapping[str, Mapping[str, EvalResult]]) -> str:
    """The regret section of results.md: per participant and policy, the mean return, the
    reference and ``reference - return``, each ``mean [low, high]``. The regret's interval is
    the reference's upper end minus the return's lower and vice versa (from the two 95%
    intervals: conservative). Participants other than the simulator: n/a."""
    if ref.missing:
        what = f"none: {ref.missing}"
    else:
        what = (
            f"{ref.kind}, {ref.value:.2f} [{ref.ci[0]:.2f}, {ref.ci[1]:.2f}] on the "
            f"{ref.participant} simulator ({ref.n_episodes} seeded episodes, 95% normal "
            f"interval; {ref.seconds:.1f} s)"
        )
    lines = [
        "## Regret",
        "",
        f"Reference: {what}. It is the perfect-information relaxation "
        "(`findrl.evaluation.optimum.hindsight_bound`): an upper bound of what any HEL policy "
        "can earn on the simulated MDP, so each regret here is an upper bound of the true one. "
        "Regret = reference − mean return; its interval combines both 95% intervals. The "
        "personas have no reference (n/a).",
        "",
        "| Participant | Policy | Return | Regret |",
        "|---|---|---|---|",
    ]
    for participant, table in cross.items():
        for name, r in table.items():
            regret = "n/a"
            if participant == ref.participant and not ref.missing:
                low, high = r.intervals.get("return", (r.avg_return, r.avg_return))
                regret = (
                    f"{ref.value - r.avg_return:.2f} "
                    f"[{ref.ci[0] - high:.2f}, {ref.ci[1] - low:.2f}]"
                )
            lines.append(f"| {participant} | {name} | {r.cell('return', digits=2)} | {regret} |")
    return "\n".join(lines)
