"""Evaluate a HEL policy in the batched env with the paper's measures that exist in simulation.

:func:`evaluate_policy` runs whole episodes in all of the env's batch rows at once (a Python
loop over steps only) and returns an :class:`EvalResult`; :func:`comparison_table` lays several
results out as the paper's Tables 2 and 3 do, with the columns a simulation can fill.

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
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from findrl.envs.find_env import Col, FindEnv
from findrl.evaluation.eligibility import NonEligibleRule, non_eligible_rule

log = logging.getLogger(__name__)

#: A HEL policy: reads an env tensordict, writes ``"action"`` (e.g. a TensorDictModule).
Policy = Callable[[TensorDictBase], TensorDictBase]

_RULES = tuple(NonEligibleRule)


@dataclass(frozen=True)
class EvalResult:
    """The measures of one policy (see the module docstring for the conventions)."""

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
    #: Non-eligible HEL moves per HEL move (:mod:`findrl.evaluation.eligibility`).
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

    def to_dict(self) -> dict[str, float]:
        """Flat, ``eval/``-namespaced scalars for a logger."""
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
        return d

    def to_markdown(self, name: str = "policy", references: list[str] | None = None) -> str:
        """One row of :func:`comparison_table` (``references``: its agreement columns)."""
        refs = list(self.agreement) if references is None else references
        cells = [
            name,
            f"{self.avg_moves:.1f}",
            f"{self.avg_turns:.1f}",
            _pct(self.success_rate),
            _pct(self.non_eligible),
            _pct(self.precondition_violations),
            _pct(self.misheard),
            *(_pct(self.agreement[r]) if r in self.agreement else "–" for r in refs),
            f"{self.avg_return:.2f}",
        ]
        return "| " + " | ".join(cells) + " |"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def comparison_table(results: Mapping[str, EvalResult]) -> str:
    """A markdown table, one row per policy, in the layout of the paper's Tables 2 and 3.

    Columns the simulation cannot fill (wrong DAs, wrong pointing, the survey) are left out;
    "Misheard" stands for SSREs and "Int. Man. Acc." is the agreement with each reference.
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
) -> EvalResult:
    """Run ``n_episodes`` whole episodes of ``policy`` in ``env`` and measure them.

    The env is seeded (``env.set_seed(seed)``) and reset first; torch's global generator is
    seeded too, inside a fork so the caller's stream is left alone. Policies run under
    ``torch.no_grad`` and TorchRL's deterministic exploration type (an ε-greedy module acts
    greedily); a policy with its own generator (``RandomPolicy``) must be rebuilt to repeat a
    run. Reference policies see the same states as ``policy`` (a shallow copy of the
    tensordict), and their choice is only compared, never executed.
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

    succ_n, ret_n, turns_n = first_n(succ), first_n(ret), first_n(turns)
    hel_moves = float(turns_n.sum())
    ne_n = first_n(ne).sum(0).double()
    result = EvalResult(
        n_episodes=n_episodes,
        max_turns=max_turns,
        seed=seed,
        success_rate=float(succ_n.double().mean()),
        avg_turns=float(turns_n.double().mean()),
        avg_moves=float((2 * turns_n + 1).double().mean()),
        avg_return=float(ret_n.double().mean()),
        precondition_violations=float(first_n(viol).sum()) / hel_moves,
        non_eligible=float(ne_n[1:].sum()) / hel_moves,
        non_eligible_by_rule={
            r.value: float(ne_n[i + 1]) / hel_moves for i, r in enumerate(_RULES)
        },
        misheard=float(first_n(mis).sum()) / (hel_moves + n_episodes),
        agreement={
            name: float(first_n(agree)[:, j].sum()) / hel_moves for j, name in enumerate(refs)
        },
    )
    log.info("evaluation (%d episodes, seed %d): %s", n_episodes, seed, _summary(result))
    return result


def _summary(r: EvalResult) -> dict[str, Any]:
    return {k.removeprefix("eval/"): round(v, 4) for k, v in r.to_dict().items()}
