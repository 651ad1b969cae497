"""Figures of the real ELDERLY-AT-HOME Find corpus that the synthetic humans are calibrated to.

Source: the authors' published expert table ``find_rule_data.json`` (MIT licence, Robotics
Laboratory, University of Illinois Chicago; the figures below are counts computed from it, as
listed in ``shared/data/README.md``). findrl runs without that file: these counts are all the
generator needs. When the file is present, :mod:`findrl.corpus.expert_table` reads it and the
tests compare the generated corpus against it.
"""

from __future__ import annotations

from collections.abc import Mapping

State = tuple[int, int, int]

#: HEL state (ot, l, o) -> what the human helper did next (counts).
HEL_ACTIONS_BY_STATE: Mapping[State, Mapping[str, int]] = {
    (0, 0, 0): {"request_ot": 133},
    (0, 1, 0): {"request_ot": 124},
    (1, 0, 0): {"request_l": 75, "negate": 46, "acknowledge": 27, "verify_ot": 14, "verify_l": 4},
    (1, 1, 0): {"verify_l": 143, "acknowledge": 77, "verify_o": 24, "verify_ot": 11},
    (1, 1, 1): {"verify_o": 104, "acknowledge": 30},
    (1, 1, 2): {"verify_o": 223, "verify_ot": 13},
    (1, 2, 0): {"verify_l": 100, "verify_o": 12, "request_l": 7},
    (2, 0, 0): {"verify_o": 132, "negate": 47},
    (2, 1, 0): {"verify_o": 35, "negate": 7},
}

#: (ot, l, o, ELD's last action) -> what the human helper did next (counts; the 34 rows with an
#: unknown ELD action left out). The generator's HEL uses these first, then the per-state ones.
HEL_ACTIONS_BY_CONTEXT: Mapping[tuple[int, int, int, str], Mapping[str, int]] = {
    (0, 0, 0, "acknowledge"): {"request_ot": 2},
    (0, 0, 0, "affirm"): {"request_ot": 11},
    (0, 0, 0, "give_l"): {"request_ot": 7},
    (0, 0, 0, "give_ot"): {"request_ot": 83},
    (0, 0, 0, "give_ot_l"): {"request_ot": 2},
    (0, 0, 0, "negate"): {"request_ot": 19},
    (0, 0, 0, "none"): {"request_ot": 8},
    (0, 1, 0, "affirm"): {"request_ot": 25},
    (0, 1, 0, "give_l"): {"request_ot": 45},
    (0, 1, 0, "give_ot"): {"request_ot": 1},
    (0, 1, 0, "give_ot_l"): {"request_ot": 8},
    (0, 1, 0, "negate"): {"request_ot": 1},
    (0, 1, 0, "none"): {"request_ot": 40},
    (1, 0, 0, "acknowledge"): {"verify_ot": 1},
    (1, 0, 0, "affirm"): {"request_l": 9, "acknowledge": 3, "verify_ot": 3, "negate": 2},
    (1, 0, 0, "give_l"): {"request_l": 8, "verify_l": 3, "negate": 2, "acknowledge": 1},
    (1, 0, 0, "give_ot"): {"request_l": 30, "acknowledge": 14, "verify_ot": 6, "negate": 3},
    (1, 0, 0, "give_ot_l"): {"acknowledge": 1},
    (1, 0, 0, "negate"): {"request_l": 7, "acknowledge": 6, "negate": 2},
    (1, 0, 0, "none"): {"negate": 37, "request_l": 17, "verify_ot": 3, "verify_l": 1},
    (1, 0, 1, "acknowledge"): {"acknowledge": 1},
    (1, 0, 1, "affirm"): {"acknowledge": 6},
    (1, 0, 1, "none"): {"verify_o": 7, "acknowledge": 5, "affirm": 1},
    (1, 0, 2, "give_l"): {"verify_o": 1},
    (1, 0, 2, "negate"): {"verify_o": 1},
    (1, 0, 2, "none"): {"negate": 7},
    (1, 1, 0, "acknowledge"): {"verify_l": 1},
    (1, 1, 0, "affirm"): {"acknowledge": 48, "verify_o": 14, "negate": 1},
    (1, 1, 0, "give_l"): {
        "verify_l": 104,
        "acknowledge": 12,
        "verify_o": 3,
        "verify_ot": 2,
        "negate": 1,
    },
    (1, 1, 0, "give_ot"): {"acknowledge": 3, "verify_o": 1, "negate": 1, "verify_ot": 1},
    (1, 1, 0, "give_ot_l"): {"verify_l": 15, "acknowledge": 10, "verify_ot": 1},
    (1, 1, 0, "negate"): {"verify_o": 2, "acknowledge": 2},
    (1, 1, 0, "none"): {
        "verify_l": 22,
        "verify_ot": 7,
        "verify_o": 4,
        "acknowledge": 2,
        "negate": 2,
    },
    (1, 1, 1, "acknowledge"): {"verify_o": 5},
    (1, 1, 1, "affirm"): {"acknowledge": 26, "verify_o": 16, "affirm": 1},
    (1, 1, 1, "give_l"): {"verify_o": 5},
    (1, 1, 1, "give_ot"): {"verify_o": 2},
    (1, 1, 1, "give_ot_l"): {"verify_o": 3},
    (1, 1, 1, "negate"): {"verify_o": 2},
    (1, 1, 1, "none"): {"verify_o": 57, "acknowledge": 1, "verify_l": 1},
    (1, 1, 2, "acknowledge"): {"verify_ot": 1},
    (1, 1, 2, "affirm"): {"verify_o": 4},
    (1, 1, 2, "give_ot"): {"verify_ot": 2, "verify_o": 1},
    (1, 1, 2, "negate"): {"verify_o": 2, "acknowledge": 1},
    (1, 1, 2, "none"): {"verify_o": 214, "verify_ot": 10, "acknowledge": 3, "request_ot": 1},
    (1, 2, 0, "acknowledge"): {"request_l": 1},
    (1, 2, 0, "affirm"): {"verify_l": 2, "request_l": 1},
    (1, 2, 0, "give_l"): {"verify_l": 13, "request_l": 2},
    (1, 2, 0, "give_ot"): {"request_l": 1, "verify_l": 1},
    (1, 2, 0, "give_ot_l"): {"request_l": 1},
    (1, 2, 0, "negate"): {"verify_l": 1},
    (1, 2, 0, "none"): {
        "verify_l": 83,
        "verify_o": 12,
        "negate": 6,
        "acknowledge": 4,
        "request_l": 1,
    },
    (2, 0, 0, "none"): {"verify_o": 132, "negate": 47},
    (2, 1, 0, "none"): {
        "verify_o": 35,
        "negate": 7,
        "verify_ot": 6,
        "acknowledge": 6,
        "verify_l": 2,
    },
}

#: ELD action -> the dialogue acts it was uttered with in the real corpus (counts; "none": no
#: utterance). Kept as the record; the generator speaks with :data:`ELD_DA_SHARES`.
ELD_DAS_BY_ACTION: Mapping[str, Mapping[str, int]] = {
    "none": {"none": 777, "reply_w": 5},
    "give_ot": {"instruct": 123, "query_yn": 23, "check": 4},
    "give_l": {"instruct": 120, "query_yn": 63, "none": 11, "check": 7, "explain": 2},
    "give_ot_l": {"instruct": 38, "query_yn": 2},
    "acknowledge": {"acknowledge": 12},
    "affirm": {"reply_y": 138, "state_y": 25, "instruct": 5},
    "negate": {"state_n": 24, "reply_n": 19, "instruct": 3},
}


#: ELD action -> the shares (percent) of the dialogue acts the synthetic ELD speaks with. The
#: real counts above lack DAs the task allows ELD (no align, no clarify, no explain of a type,
#: 12 acknowledgements in all): a classifier trained on them cannot tell an "okay" from a
#: "yes", and people meeting the robot say both. So every DA the task allows an action gets a
#: share, the real corpus' order kept (instruct first, reply-y before state-y). ``none`` is
#: decided by the situation (silence, or "I don't know" when asked where: ``p_unsure``).
#:
#: ============  ============================================================================
#: give_ot       instruct 70, query_yn 12, explain 10, check 8
#: give_l        instruct 58, query_yn 20, explain 8, check 7, none 7 (a pointing gesture alone)
#: give_ot_l     instruct 72, explain 14, query_yn 14
#: acknowledge   acknowledge 75, align 25
#: affirm        reply_y 75, state_y 17, instruct 8
#: negate        state_n 45, reply_n 36, clarify 12, instruct 7
#: ============  ============================================================================
#:
#: The shares stay close to the real ones where the real corpus has the DA (a user simulator
#: trained on the corpus predicts ELD's DA from them: the more even, the less predictable).
ELD_DA_SHARES: Mapping[str, Mapping[str, float]] = {
    "give_ot": {"instruct": 70, "query_yn": 12, "explain": 10, "check": 8},
    "give_l": {"instruct": 58, "query_yn": 20, "explain": 8, "check": 7, "none": 7},
    "give_ot_l": {"instruct": 72, "explain": 14, "query_yn": 14},
    "acknowledge": {"acknowledge": 75, "align": 25},
    "affirm": {"reply_y": 75, "state_y": 17, "instruct": 8},
    "negate": {"state_n": 45, "reply_n": 36, "clarify": 12, "instruct": 7},
}

#: (HEL's previous action, ELD action) -> DA shares (percent) that replace
#: :data:`ELD_DA_SHARES` in that context: the answer to "where is it?" is mostly a wh-reply
#: ("in the drawer, I think"), which the task allows give L only there.
#:
#: ========================  ==============================================================
#: request_l -> give_l       reply_w 50, instruct 30, query_yn 8, explain 7, check 5
#: ========================  ==============================================================
ELD_DA_SHARES_AFTER: Mapping[tuple[str, str], Mapping[str, float]] = {
    ("request_l", "give_l"): {
        "reply_w": 50,
        "instruct": 30,
        "query_yn": 8,
        "explain": 7,
        "check": 5,
    },
}
