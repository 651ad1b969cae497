"""Evaluate a HEL policy in the batched env with the paper's measures that exist in simulation.

:func:`evaluate_policy` runs whole episodes in all of the env's batch rows at once (a Python
loop over steps only) and returns an :class:`EvalResult`; :func:`comparison_table` lays several
results out as the paper's Tables 2 and 3 do, with the columns a simulation can fill, and
:func:`participant_table` is the cross-evaluation table of one participant (or of several
pooled by :func:`pool`).

Counting conventions (the paper's §5.3):

* a **turn** is one HEL move and ELD's answer (one env step); ``avg_turns`` is HEL moves per
  episode.
* a **move** is one party's action. ELD opens and answers every HEL move, so an episode of
  ``t`` turns has ``2·t + 1`` moves (``avg_moves``). The paper's "12.6 average moves,
  equivalent to 6.3 turns" halves the moves; its turns are therefore ``avg_moves / 2`` =
  ``avg_turns + 0.5`` here.
* **success**: ELD affirms the target HEL shows within ``max_turns`` turns (the user study:
  15). An episode still running after ``max_turns`` turns is cut (a failure; the env's own
  limit M also ends episodes).
* per-move rates (precondition violations, non-eligible moves, agreement) are per HEL move;
  ``misheard`` is per ELD move (the opening included).

Which episodes count: with batch ``B`` every row runs ``ceil(n / B)`` episodes and the first
``n`` by (episode number, row) are kept. The choice does not depend on how the episodes go, so
short episodes are not over-represented (taking the first ``n`` episodes to *finish* would).

Intervals: every measure has a 95% percentile bootstrap interval over episodes (1,000
resamples, seeded by the evaluation's seed, so a repeated evaluation gives the same interval).
A per-move rate is resampled as a ratio (the resample's moves of that kind over its HEL moves),
so long episodes weigh as much as they do in the rate itself. A pooled result resamples each
participant's episodes separately (a stratified bootstrap: every resample keeps each
participant's share).

Ranking: :func:`selection_score` is the one criterion checkpoints are selected and policies
ranked by: mean return minus :data:`~findrl.trainers.selection.NON_ELIGIBLE_COST` per
non-eligible move per episode (:mod:`findrl.trainers.selection`, where the trainers'
checkpoint selection reads it).
Success alone cannot rank policies: a policy that always plays ``verify_o`` reaches 0.90
success with 27% precondition violations.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from findrl.envs.eligibility import NonEligibleRule, non_eligible_rule
from findrl.envs.find_env import Col, FindEnv
from findrl.trainers.selection import selection_score

log = logging.getLogger(__name__)

#: A HEL policy: reads an env tensordict, writes ``"action"`` (e.g. a TensorDictModule).
Policy = Callable[[TensorDictBase], TensorDictBase]

_RULES = tuple(NonEligibleRule)

#: Bootstrap resamples and interval level of every :class:`EvalResult`.
N_BOOTSTRAP = 1000
CI_LEVEL = 0.95


@dataclass(frozen=True)
class Episodes:
    """Per-episode measures of an evaluation, one row per episode (in the kept order).

    ``non_eligible`` has one column per :class:`NonEligibleRule` (in its order), ``agreement``
    one per reference policy (``references``); ``strata`` are the sizes of the consecutive
    groups a pooled result was made of (one group for a single evaluation).
    """

    success: torch.Tensor  # (n,) bool
    turns: torch.Tensor  # (n,) long: HEL moves
    returns: torch.Tensor  # (n,) float64
    violations: torch.Tensor  # (n,) long: HEL moves that broke a precondition
    non_eligible: torch.Tensor  # (n, rules) long
    misheard: torch.Tensor  # (n,) long: misheard ELD moves
    agreement: torch.Tensor  # (n, refs) long
    references: tuple[str, ...] = ()
    strata: tuple[int, ...] = ()

    def __len__(self) -> int:
        return int(self.success.shape[0])

    @staticmethod
    def cat(parts: Sequence[Episodes]) -> Episodes:
        """The episodes of ``parts`` one after the other, each part its own stratum."""
        if not parts:
            raise ValueError("Episodes.cat: nothing to pool")
        refs = parts[0].references
        if any(p.references != refs for p in parts):
            raise ValueError(
                f"cannot pool evaluations with different reference policies: "
                f"{[p.references for p in parts]}"
            )

        def cat(name: str) -> torch.Tensor:
            return torch.cat([getattr(p, name) for p in parts])

        return Episodes(
            success=cat("success"),
            turns=cat("turns"),
            returns=cat("returns"),
            violations=cat("violations"),
            non_eligible=cat("non_eligible"),
            misheard=cat("misheard"),
            agreement=cat("agreement"),
            references=refs,
            strata=tuple(s for p in parts for s in (p.strata or (len(p),))),
        )


def _bootstrap_weights(
    strata: Sequence[int], n_resamples: int, generator: torch.Generator
) -> torch.Tensor:
    """(resamples, n) counts: how often each episode is drawn, within its stratum."""
    n = sum(strata)
    w = torch.zeros(n_resamples, n, dtype=torch.float64)
    start = 0
    for size in strata:
        idx = torch.randint(size, (n_resamples, size), generator=generator) + start
        w.scatter_add_(1, idx, torch.ones(n_resamples, size, dtype=torch.float64))
        start += size
    return w


def _measures(ep: Episodes) -> tuple[list[str], torch.Tensor, torch.Tensor]:
    """Each measure as a ratio of two per-episode sums: (names, numerators, denominators)."""
    n = len(ep)
    ones = torch.ones(n, dtype=torch.float64)
    turns = ep.turns.double()
    ne = ep.non_eligible.double()
    names = ["success", "turns", "moves", "return", "precondition_violations", "non_eligible"]
    nums = [ep.success.double(), turns, 2 * turns + 1, ep.returns.double(), ep.violations.double()]
    nums.append(ne.sum(-1))
    dens = [ones, ones, ones, ones, turns, turns]
    for i, r in enumerate(_RULES):
        names.append(f"non_eligible/{r.value}")
        nums.append(ne[:, i])
        dens.append(turns)
    names.append("misheard")
    nums.append(ep.misheard.double())
    dens.append(turns + 1)
    for j, ref in enumerate(ep.references):
        names.append(f"agreement/{ref}")
        nums.append(ep.agreement[:, j].double())
        dens.append(turns)
    return names, torch.stack(nums, -1), torch.stack(dens, -1)


def intervals(
    ep: Episodes, seed: int, n_resamples: int = N_BOOTSTRAP, level: float = CI_LEVEL
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap intervals of every measure (see the module docstring).

    Resamples run in chunks, so memory stays small for pooled evaluations of many episodes.
    ``n_resamples = 0`` gives no intervals (the periodic evaluations during training).
    """
    if n_resamples < 0:
        raise ValueError(f"n_resamples = {n_resamples!r}: expected >= 0 (0: no intervals)")
    if n_resamples == 0:
        return {}
    if not 0.0 < level < 1.0:
        raise ValueError(f"level = {level!r}: expected a probability in (0, 1)")
    names, num, den = _measures(ep)
    gen = torch.Generator().manual_seed(seed)
    stats = []
    for start in range(0, n_resamples, 100):
        w = _bootstrap_weights(ep.strata or (len(ep),), min(100, n_resamples - start), gen)
        stats.append((w @ num) / (w @ den).clamp_min(1e-12))
    s = torch.cat(stats)
    alpha = (1.0 - level) / 2
    q = torch.quantile(s, torch.tensor([alpha, 1.0 - alpha], dtype=torch.float64), dim=0)
    return {k: (float(q[0, i]), float(q[1, i])) for i, k in enumerate(names)}


@dataclass(frozen=True)
class EvalResult:
    """The measures of one policy (see the module docstring for the conventions).

    Built by :meth:`from_episodes` from the per-episode measures, which it keeps
    (``episodes``, not compared: two results are equal when their measures are).
    """

    n_episodes: int
    max_turns: int
    seed: int
    #: Share of episodes in which HEL found the target within ``max_turns`` turns.
    success_rate: float
    avg_turns: float
    #: HEL + ELD moves per episode: ``2 · avg_turns + 1``.
    avg_moves: float
    #: Sum of the env's rewards per episode (precondition penalties included).
    avg_return: float
    #: HEL moves that break a precondition, per HEL move.
    precondition_violations: float
    #: Non-eligible HEL moves per HEL move (:mod:`findrl.envs.eligibility`).
    non_eligible: float
    #: The same, split by the rule that made the move non-eligible (sums to ``non_eligible``).
    non_eligible_by_rule: dict[str, float] = field(default_factory=dict)
    #: ELD moves whose O_T or L HEL misheard (the error module), per ELD move: the simulated
    #: counterpart of the paper's serious speech-recognition errors (SSREs).
    misheard: float = 0.0
    #: Per reference policy: share of HEL moves where the reference, on the same state, would
    #: have taken the same HEL action (the DA is not compared): the paper's interaction-manager
    #: accuracy against the corpus (approach 2) and against HBATN (approach 3).
    agreement: dict[str, float] = field(default_factory=dict)
    #: 95% bootstrap interval (low, high) of each measure, by short name: ``success``,
    #: ``turns``, ``moves``, ``return``, ``precondition_violations``, ``non_eligible``,
    #: ``non_eligible/<rule>``, ``misheard``, ``agreement/<reference>``.
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    episodes: Episodes | None = field(default=None, compare=False, repr=False)

    @classmethod
    def from_episodes(
        cls, ep: Episodes, max_turns: int, seed: int, n_resamples: int = N_BOOTSTRAP
    ) -> EvalResult:
        """The measures of ``ep`` with their intervals (bootstrap seeded by ``seed``)."""
        n = len(ep)
        if n < 1:
            raise ValueError("EvalResult.from_episodes: no episodes")
        hel_moves = float(ep.turns.sum())
        ne = ep.non_eligible.sum(0).double()
        return cls(
            n_episodes=n,
            max_turns=max_turns,
            seed=seed,
            success_rate=float(ep.success.double().mean()),
            avg_turns=float(ep.turns.double().mean()),
            avg_moves=float((2 * ep.turns + 1).double().mean()),
            avg_return=float(ep.returns.double().mean()),
            precondition_violations=float(ep.violations.sum()) / hel_moves,
            non_eligible=float(ne.sum()) / hel_moves,
            non_eligible_by_rule={r.value: float(ne[i]) / hel_moves for i, r in enumerate(_RULES)},
            misheard=float(ep.misheard.sum()) / (hel_moves + n),
            agreement={
                name: float(ep.agreement[:, j].sum()) / hel_moves
                for j, name in enumerate(ep.references)
            },
            intervals=intervals(ep, seed, n_resamples),
            episodes=ep,
        )

    @property
    def score(self) -> float:
        """:func:`selection_score` of this result."""
        return selection_score(self.to_dict())

    def to_dict(self) -> dict[str, float]:
        """Flat, ``eval/``-namespaced scalars for a logger (intervals as ``eval/<m>_ci_low``
        and ``eval/<m>_ci_high``, e.g. ``eval/return_ci_low``)."""
        d: dict[str, float] = {
            "eval/n_episodes": float(self.n_episodes),
            "eval/success_rate": self.success_rate,
            "eval/avg_turns": self.avg_turns,
            "eval/avg_moves": self.avg_moves,
            "eval/avg_return": self.avg_return,
            "eval/precondition_violations": self.precondition_violations,
            "eval/non_eligible": self.non_eligible,
            "eval/misheard": self.misheard,
        }
        d.update({f"eval/non_eligible/{k}": v for k, v in self.non_eligible_by_rule.items()})
        d.update({f"eval/agreement/{k}": v for k, v in self.agreement.items()})
        for k, (low, high) in self.intervals.items():
            d[f"eval/{k}_ci_low"], d[f"eval/{k}_ci_high"] = low, high
        return d

    def cell(self, measure: str, percent: bool = False, digits: int = 1) -> str:
        """``mean [low, high]`` of one measure (its short name, see ``intervals``)."""
        mean = _mean_of(measure)(self)
        fmt = (lambda x: f"{100 * x:.{digits}f}%") if percent else (lambda x: f"{x:.{digits}f}")
        if measure not in self.intervals:
            return fmt(mean)
        low, high = self.intervals[measure]
        return f"{fmt(mean)} [{fmt(low)}, {fmt(high)}]"

    def to_markdown(self, name: str = "policy", references: list[str] | None = None) -> str:
        """One row of :func:`comparison_table` (``references``: its agreement columns)."""
        refs = list(self.agreement) if references is None else references
        cells = [
            name,
            self.cell("moves"),
            self.cell("turns"),
            self.cell("success", percent=True),
            self.cell("non_eligible", percent=True),
            self.cell("precondition_violations", percent=True),
            _pct(self.misheard),
            *(_pct(self.agreement[r]) if r in self.agreement else "–" for r in refs),
            self.cell("return", digits=2),
        ]
        return "| " + " | ".join(cells) + " |"


def _mean_of(measure: str) -> Callable[[EvalResult], float]:
    if measure.startswith("non_eligible/"):
        rule = measure.removeprefix("non_eligible/")
        return lambda r: r.non_eligible_by_rule[rule]
    if measure.startswith("agreement/"):
        ref = measure.removeprefix("agreement/")
        return lambda r: r.agreement[ref]
    attr = {"success": "success_rate", "turns": "avg_turns", "moves": "avg_moves"}
    attr |= {"return": "avg_return"}
    name = attr.get(measure, measure)
    return lambda r: getattr(r, name)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def pool(results: Sequence[EvalResult], seed: int | None = None) -> EvalResult:
    """One result of several evaluations' episodes together (e.g. every participant's).

    Each evaluation is a stratum of the bootstrap (see the module docstring); ``seed``
    (default: the first result's) seeds it.
    """
    if not results:
        raise ValueError("pool: no results to pool")
    if any(r.episodes is None for r in results):
        raise ValueError("pool: every result needs its per-episode measures (evaluate_policy's)")
    if len({r.max_turns for r in results}) > 1:
        raise ValueError(f"pool: different max_turns {sorted({r.max_turns for r in results})}")
    ep = Episodes.cat([r.episodes for r in results])  # type: ignore[misc]
    return EvalResult.from_episodes(
        ep, results[0].max_turns, results[0].seed if seed is None else seed
    )


def comparison_table(results: Mapping[str, EvalResult]) -> str:
    """A markdown table, one row per policy, in the layout of the paper's Tables 2 and 3.

    Columns the simulation cannot fill (wrong DAs, wrong pointing, the survey) are left out;
    "Misheard" stands for SSREs and "Int. Man. Acc." is the agreement with each reference.
    Cells with an interval read ``mean [low, high]`` (95% bootstrap over episodes).
    """
    refs: list[str] = []
    for r in results.values():
        refs.extend(k for k in r.agreement if k not in refs)
    header = [
        "Policy",
        "Avg. #Moves",
        "Avg. #Turns",
        "Success Rate",
        "Non-elig. Actions",
        "Precond. Viol.",
        "Misheard (SSRE)",
        *(f"Int. Man. Acc. vs {r}" for r in refs),
        "Avg. Return",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines.extend(r.to_markdown(name, refs) for name, r in results.items())
    return "\n".join(lines)


def participant_table(results: Mapping[str, EvalResult]) -> str:
    """The cross-evaluation table of one participant: a row per policy with its rank by
    :func:`selection_score`, success, turns, mean return, non-eligible moves (all and by
    rule), each ``mean [low, high]`` (95% bootstrap interval over episodes)."""
    ranked = sorted(results, key=lambda k: results[k].score, reverse=True)
    rank = {name: i + 1 for i, name in enumerate(ranked)}
    header = ["Policy", "Rank", "Score", "Success", "Turns", "Return", "Non-elig."]
    header += [f"NE: {r.value}" for r in _RULES]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, r in results.items():
        cells = [
            name,
            str(rank[name]),
            f"{r.score:.2f}",
            r.cell("success", percent=True),
            r.cell("turns"),
            r.cell("return", digits=2),
            r.cell("non_eligible", percent=True),
            *(r.cell(f"non_eligible/{rule.value}", percent=True) for rule in _RULES),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _misheard(state: torch.Tensor) -> torch.Tensor:
    """Whether ELD's last move was misheard: a first utterance of O_T / L that HEL got wrong."""
    c = state[..., : len(Col)]
    ot = (c[..., Col.OT_HEARD] == 1) & (c[..., Col.HEL_OT] != c[..., Col.TARGET])
    l = (c[..., Col.L_HEARD] == 1) & (c[..., Col.HEL_LOC] != c[..., Col.INTENDED])
    return ot | l


def _base_env(env: EnvBase) -> FindEnv:
    base = getattr(env, "base_env", env)
    if not isinstance(base, FindEnv):
        raise TypeError(f"evaluate_policy needs a FindEnv (or a TransformedEnv of one), got {env}")
    return base


def evaluate_policy(
    env: EnvBase,
    policy: Policy,
    n_episodes: int,
    max_turns: int,
    *,
    seed: int,
    reference_policies: Mapping[str, Policy] | None = None,
    n_resamples: int = N_BOOTSTRAP,
) -> EvalResult:
    """Run ``n_episodes`` whole episodes of ``policy`` in ``env`` and measure them.

    The env is seeded (``env.set_seed(seed)``) and reset first; torch's global generator is
    seeded too, inside a fork so the caller's stream is left alone. Policies run under
    ``torch.no_grad`` and TorchRL's deterministic exploration type (an ε-greedy module acts
    greedily); a policy with its own generator (``RandomPolicy``) must be rebuilt to repeat a
    run. Reference policies see the same states as ``policy`` (a shallow copy of the
    tensordict), and their choice is only compared, never executed. The result keeps the
    per-episode measures and their bootstrap intervals (``n_resamples`` resamples, seeded by
    ``seed``; the bootstrap has its own generator and leaves torch's global one alone).
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes = {n_episodes!r}: expected at least 1")
    if max_turns < 1:
        raise ValueError(f"max_turns = {max_turns!r}: expected at least 1")
    refs = dict(reference_policies or {})
    base = _base_env(env)
    B = int(env.batch_size[0]) if len(env.batch_size) else 1
    k = math.ceil(n_episodes / B)
    pair_action = base.pairs_of_action()
    rows = torch.arange(B)
    n_rules, n_refs = len(_RULES), len(refs)

    # current episode of each row
    cur_ret = torch.zeros(B)
    cur_turns = torch.zeros(B, dtype=torch.long)
    cur_viol = torch.zeros(B, dtype=torch.long)
    cur_ne = torch.zeros(B, n_rules + 1, dtype=torch.long)  # column 0: eligible
    cur_mis = torch.zeros(B, dtype=torch.long)
    cur_agree = torch.zeros(B, n_refs, dtype=torch.long)
    # finished episodes: (row, episode number)
    succ = torch.zeros(B, k, dtype=torch.bool)
    ret = torch.zeros(B, k)
    turns = torch.zeros(B, k, dtype=torch.long)
    viol = torch.zeros(B, k, dtype=torch.long)
    ne = torch.zeros(B, k, n_rules + 1, dtype=torch.long)
    mis = torch.zeros(B, k, dtype=torch.long)
    agree = torch.zeros(B, k, n_refs, dtype=torch.long)
    finished = torch.zeros(B, dtype=torch.long)

    with (
        torch.random.fork_rng(devices=[]),
        torch.no_grad(),
        set_exploration_type(ExplorationType.DETERMINISTIC),
    ):
        torch.manual_seed(seed)
        env.set_seed(seed)
        td = env.reset()
        cur_mis += _misheard(td.get("state")).long()
        # every episode ends within max_turns steps, so k · max_turns steps finish them all
        for _ in range(k * max_turns):
            if bool((finished >= k).all()):
                break
            ref_actions = [ref(td.copy()).get("action").reshape(B) for ref in refs.values()]
            td = policy(td)
            action = td.get("action").reshape(B)
            state = td.get("state")
            allowed = td.get("action_mask").gather(-1, action.unsqueeze(-1)).squeeze(-1)
            hel_act = pair_action[action]
            rule = non_eligible_rule(state, hel_act, allowed, base.task)
            td = env.step(td)
            nxt = td.get("next")
            nstate = nxt.get("state")
            done = nxt.get("done").reshape(B)
            term = nxt.get("terminated").reshape(B)

            cur_ret += nxt.get("reward").reshape(B)
            cur_turns += 1
            cur_viol += (~allowed).long()
            cur_ne[rows, rule] += 1
            cur_mis += _misheard(nstate).long()
            for j, ra in enumerate(ref_actions):
                cur_agree[:, j] += (pair_action[ra] == hel_act).long()

            cut = (cur_turns >= max_turns) & ~done
            ended = done | cut
            keep = ended & (finished < k)
            r, e = keep.nonzero().squeeze(-1), finished[keep]
            succ[r, e] = term[r] & (cur_turns[r] <= max_turns)
            ret[r, e], turns[r, e], viol[r, e] = cur_ret[r], cur_turns[r], cur_viol[r]
            ne[r, e], mis[r, e], agree[r, e] = cur_ne[r], cur_mis[r], cur_agree[r]
            finished += ended.long()
            for acc in (cur_ret, cur_turns, cur_viol, cur_ne, cur_mis, cur_agree):
                acc[ended] = 0

            if bool(cut.any()):  # end the episodes the evaluator cuts, so they are reset
                nxt.set("truncated", nxt.get("truncated") | cut.reshape(-1, 1))
                nxt.set("done", nxt.get("done") | cut.reshape(-1, 1))
            td = env.maybe_reset(env.step_mdp(td))
            if bool(ended.any()):  # ELD's opening of the new episodes
                cur_mis[ended] = _misheard(td.get("state"))[ended].long()
    if not bool((finished >= k).all()):  # pragma: no cover - the step bound forbids it
        raise RuntimeError("evaluation ended before every episode finished")

    def first_n(x: torch.Tensor) -> torch.Tensor:
        # (B, k, ...) -> episodes in (episode number, row) order, the first n
        return x.transpose(0, 1).reshape(B * k, *x.shape[2:])[:n_episodes]

    episodes = Episodes(
        success=first_n(succ),
        turns=first_n(turns),
        returns=first_n(ret).double(),
        violations=first_n(viol),
        non_eligible=first_n(ne)[:, 1:],
        misheard=first_n(mis),
        agreement=first_n(agree),
        references=tuple(refs),
    )
    result = EvalResult.from_episodes(episodes, max_turns, seed, n_resamples)
    log.info("evaluation (%d episodes, seed %d): %s", n_episodes, seed, _summary(result))
    return result


def _summary(r: EvalResult) -> dict[str, Any]:
    # the means only: the intervals are in the result
    d = r.to_dict()
    return {k.removeprefix("eval/"): round(v, 4) for k, v in d.items() if "_ci_" not in k}
