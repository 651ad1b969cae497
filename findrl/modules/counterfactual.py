"""Counterfactual training examples for the user simulator: HEL moves the corpus never shows.

The simulator (:mod:`findrl.modules.user_simulator`) learns ELD's answer to a HEL move only
where the corpus shows that move. The corpus' helpers are people: they never say "yes" or "no"
to "get me the red cup", nor "yes" into a silence. On those inputs the network extrapolates,
and it extrapolates from the nearest moves it has seen: a bare "no" in the corpus is HEL's
"it's not here" after a search, which ELD answers with another place. A learned policy finds
that out at once (DQN, and SB3's DQN and PPO on ``findrl/Find-v0``, open every "get me the red
cup" with ``negate``: the simulated ELD then names a location 85-89% of the time).

**Method: counterfactual data augmentation.** For every context of the corpus (the state before
a HEL move of a training trial: ELD's beliefs, ELD's last move, what ELD has given), the rule
table below adds the HEL moves a person never makes there, each with the answer a person
gives; the simulator is trained on them next to the real moves, at a small total weight
(``simulator.trainer.counterfactual_weight``). Why this and not the alternatives:

* an ensemble-disagreement (out-of-distribution) penalty tells the agent *that* the simulator
  does not know, not what a person does; it changes the reward, so every policy and baseline
  would be judged on another MDP, and it needs an ensemble in the env's hot loop;
* eligibility-aware training (masking or penalising non-eligible moves in the agent) leaves the
  simulated person wrong for every other user of it (the gym env, SB3, any new agent);
* the augmentation fixes the simulated person itself, costs nothing at run time, keeps the
  network and its checkpoint layout, and the rules are a table a reader can check. It is
  limited to what the simulator's features can tell apart (see *Limits*).

Rule table (:data:`COUNTERFACTUAL_RULES`; a counterfactual HEL move is *bare*: it points at,
holds, names and is about nothing, as the environment encodes a yes/no/okay that is not
HEL's "it's not here"; every dialogue act of the action is added):

=====================  ==========================  ===============================================
rule                   HEL moves                   when ELD's last move ...
=====================  ==========================  ===============================================
``yes_no_to_request``  affirm, negate              gave O_T and/or L (``give_ot``, ``give_l``,
                                                   ``give_ot_l``): a request or an instruction,
                                                   however worded ("can you get me the cup?" asks
                                                   for a cup, not for a yes or a no)
``response_to_silence``  affirm, negate,           was silent (``none``, also "I don't know"),
                       acknowledge                 including the trial's silent opening
``yes_to_statement``   affirm                      was an acknowledge, affirm or negate (a
                                                   statement, no question in it)
=====================  ==========================  ===============================================

Everywhere, HEL's ``negate`` right after its own ``verify_l`` / ``verify_o`` is left out: that
"no" reports what HEL found ("it's not here") and the corpus shows ELD's answer to it.

The answer in every rule is the same, and it is what the corpus' own ELD does when HEL's move
gives it nothing to act on (its answer to an unprompted ``affirm``): ELD says nothing new
(action ``none``, DA ``none``) and its beliefs of HEL's knowledge stay as they were. The person
waits for the robot to act on the request, or is puzzled by a "no" that answers nothing; they
do not volunteer a location. The turn is spent and nothing is learnt, so such a move is never
better than the move that would have done something.

Not covered here, and why: ``verify_*`` before its slot was uttered breaks the paper's
preconditions, and the environment replaces it by waiting (``preconditions: penalty`` or
``mask``), so the simulator never answers it there; a request for what ELD has just given is
in the corpus already (augmentation's ``forget_ot``: ELD gives it again).

Weight: the counterfactual examples together weigh ``counterfactual_weight`` times the real
training examples in the loss (each real example weighs 1; default 2.0, so the real moves keep
a third of it). Nearly every counterfactual input is one the corpus never shows, so the weight
takes little from the real moves there; it has to be large enough for the answer to be learnt
before early stopping (on the real validation loss) ends the training, against the pull of the
nearby real moves (HEL's "okay" after a request, its "it's not here"). Measured on the default
corpus (ELD opens with O_T, HEL answers "No"; the simulator's draws in the env), ELD named a
location in 83% of draws without the examples, 29% at weight 0.35, 23% at 0.5, 12% at 1.0,
3.5% at 2.0 and 2.0% at 3.0; the corpus expert's return, which leans on the simulator's guesses
where the corpus is silent (below), fell the more the larger the weight. The rules
``response_to_silence`` and ``yes_to_statement`` add only inputs the training corpus never
shows; ``yes_no_to_request`` also where it does (the generator's helper sometimes answers "can
you get me the cup?" with "no", and its ELD then names a place): there the counterfactual
examples outnumber the real ones and mostly win, which is intended.

A "no" after ELD's statement (acknowledge, affirm, negate) is left out: in the corpus that
bare "no" is HEL's "it's not there" after a search, and since the simulator does not see HEL's
previous move, counterfactual ones there taught it to answer the real ones with silence too
(measured: 7 more wrong actions among 345 real test moves).

Limits: the simulator does not see HEL's previous move, so where the corpus shows a
counterfactual input for another reason, the corpus' answer is kept: a bare "no" into a silence
that followed HEL's "okay" is the same input as the corpus' "it's not here" into a silence after
a search, and gets another place from ELD. The first move of an episode, the one the exploit
used, has no such ambiguity.

The network also generalises across HEL's moves in a context: trained on these examples, ELD
answers HEL's *wait* (``none``, which is also what a move that breaks a precondition becomes
under ``preconditions: penalty``) after a request with silence more often, as the corpus' own
ELD does, where before it often volunteered a location. The corpus expert (and DAgger, which
imitates it) repeats a verify O before ELD has said where, so each wait is followed by another
violation: its return falls (default run, seed 0: -24.3 to -112.7), HBATN's and
DQN's do not.

Example::

    >>> from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=5, seed=0))
    >>> cf = counterfactual_examples(trials, task)
    >>> sorted(set(cf["rule"].tolist())) == list(range(len(COUNTERFACTUAL_RULES)))
    True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict

from findrl.corpus.schema import Trial
from findrl.modules.features import (
    HEAD_NAMES,
    HO_CODE,
    Match,
    OtCode,
    PointingKind,
    Seen,
    SimulatorFeatures,
    examples_from_trials,
)
from findrl.task import EldAction, FindTask, HelAction, Speaker

#: HEL's moves after which its ``negate`` reports what it found ("it's not here").
LOOKS = (HelAction.verify_l, HelAction.verify_o)


@dataclass(frozen=True)
class CounterfactualRule:
    """One row of the rule table: HEL's ``moves`` after ELD's ``eld_actions``."""

    name: str
    hel_actions: tuple[HelAction, ...]
    eld_actions: tuple[EldAction, ...]
    #: ELD's answer (action, DA name); its beliefs stay as they were.
    answer: tuple[EldAction, str] = (EldAction.none, "none")
    #: Also where the corpus shows the same input (else only inputs the corpus never shows).
    overrides_corpus: bool = False


COUNTERFACTUAL_RULES: tuple[CounterfactualRule, ...] = (
    CounterfactualRule(
        "yes_no_to_request",
        (HelAction.affirm, HelAction.negate),
        (EldAction.give_ot, EldAction.give_l, EldAction.give_ot_l),
        overrides_corpus=True,
    ),
    CounterfactualRule(
        "response_to_silence",
        (HelAction.affirm, HelAction.negate, HelAction.acknowledge),
        (EldAction.none,),
    ),
    CounterfactualRule(
        "yes_to_statement",
        (HelAction.affirm,),
        (EldAction.acknowledge, EldAction.affirm, EldAction.negate),
    ),
)

#: The codes of a bare HEL move's blocks (everything but its action and DA).
_BARE: dict[str, int] = {
    "pointing_kind": int(PointingKind.none),
    "pointing_match": int(Match.none),
    "ho_action": HO_CODE[None],
    "ho_match": int(Match.none),
    "hel_ot": int(OtCode.none),
    "loc_has_target": int(Seen.none),
    "shown_is_target": int(Seen.none),
}


def previous_hel_actions(trials: Sequence[Trial]) -> list[int]:
    """HEL's move before each example of :func:`~findrl.modules.features.examples_from_trials`
    (in its order; -1 where HEL had not moved yet in the trial)."""
    out: list[int] = []
    for trial in trials:
        last_hel = -1
        for i, m in enumerate(trial.moves):
            if m.speaker is Speaker.ELD:
                continue
            nxt = trial.moves[i + 1] if i + 1 < len(trial.moves) else None
            if nxt is not None and nxt.speaker is Speaker.ELD:
                out.append(last_hel)
            last_hel = int(HelAction[m.action])
    return out


def counterfactual_examples(
    trials: Sequence[Trial],
    task: FindTask,
    rules: Sequence[CounterfactualRule] = COUNTERFACTUAL_RULES,
) -> TensorDict:
    """The counterfactual examples of the contexts of ``trials`` (see the module docstring).

    Same keys as :func:`~findrl.modules.features.examples_from_trials` (``trial`` is the
    source context's trial), plus ``rule``: the index in ``rules`` of the rule that made it,
    and ``source``: the index of the real example whose context it copies.
    One example per (context, rule, HEL action, DA of the action); a context repeated in the
    corpus is repeated here as often.
    """
    feats = SimulatorFeatures(task)
    real = examples_from_trials(trials, task)
    prev_hel = torch.tensor(previous_hel_actions(trials), dtype=torch.long)
    if prev_hel.numel() != real.batch_size[0]:  # the two walks must see the same moves
        raise AssertionError(f"{prev_hel.numel()} contexts for {real.batch_size[0]} examples")
    col = {n: i for i, n in enumerate(feats.names)}
    codes = real["codes"]
    radix = torch.cumprod(torch.cat([torch.ones(1, dtype=torch.long), feats.sizes[:-1]]), 0)
    seen_inputs = (codes * radix).sum(-1).unique()
    eld_prev = codes[:, col["eld_prev_action"]]
    looked = torch.isin(prev_hel, torch.tensor([int(a) for a in LOOKS]))
    out_codes, out_targets, out_trial, out_rule, out_source = [], [], [], [], []
    example_ix = torch.arange(codes.shape[0])
    for ri, rule in enumerate(rules):
        at = torch.isin(eld_prev, torch.tensor([int(a) for a in rule.eld_actions]))
        for action in rule.hel_actions:
            rows = at & ~looked if action is HelAction.negate else at
            ctx = codes[rows]
            if not ctx.shape[0]:
                continue
            for da in task.hel_action(action.name).das:
                c = ctx.clone()
                c[:, col["hel_action"]] = int(action)
                c[:, col["hel_da"]] = task.da_index(da)
                for name, value in _BARE.items():
                    c[:, col[name]] = value
                keep = rule.overrides_corpus | ~torch.isin((c * radix).sum(-1), seen_inputs)
                c, src = c[keep], ctx[keep]
                n = c.shape[0]
                if not n:
                    continue
                eld_action, eld_da = rule.answer
                tgt = torch.stack(
                    [
                        src[:, col["belief_ot"]],
                        src[:, col["belief_l"]],
                        src[:, col["belief_o"]],
                        torch.full((n,), task.da_index(eld_da), dtype=torch.long),
                        torch.full((n,), int(eld_action), dtype=torch.long),
                    ],
                    -1,
                )
                out_codes.append(c)
                out_targets.append(tgt)
                out_trial.append(real["trial"][rows][keep])
                out_source.append(example_ix[rows][keep])
                out_rule.append(torch.full((n,), ri, dtype=torch.long))
    if out_codes:
        codes_t, tgt_t = torch.cat(out_codes), torch.cat(out_targets)
        trial_t, rule_t = torch.cat(out_trial), torch.cat(out_rule)
        source_t = torch.cat(out_source)
    else:
        codes_t = torch.zeros(0, feats.n_blocks, dtype=torch.long)
        tgt_t = torch.zeros(0, len(HEAD_NAMES), dtype=torch.long)
        trial_t = rule_t = source_t = torch.zeros(0, dtype=torch.long)
    return TensorDict(
        {
            "codes": codes_t,
            "features": feats.encode(codes_t),
            **{h: tgt_t[:, j] for j, h in enumerate(HEAD_NAMES)},
            "trial": trial_t,
            "rule": rule_t,
            "source": source_t,
        },
        batch_size=[codes_t.shape[0]],
    )
