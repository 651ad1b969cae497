"""Easy data augmentation (EDA, Wei & Zou 2019) of sentences for the DA classifier.

The four operations of the paper's §5.1: synonym replacement (SR), random insertion (RI),
random swap (RS) and random deletion (RD). They work on whitespace tokens; a token's leading and
trailing punctuation stays with it ("cup?" -> "mug?"), because "?" and "," carry much of a
dialogue act and EDA's original step of stripping all punctuation would throw that away.
Stop words are never replaced, nor used as the source of an insertion.

Differences from the reference implementation, on purpose: :func:`augment` returns only
*distinct* sentences that differ from the input (duplicates would just weight a sentence
more), draws the techniques round-robin until it has ``n_aug`` of them or runs out of tries,
and takes its random source and synonym source as arguments (seeded, offline).

Example::

    >>> import random
    >>> from findrl.perception.synonyms import TaskLexiconSynonyms
    >>> lex = TaskLexiconSynonyms([["cup", "mug"], ["drawer", "bottom drawer"]])
    >>> synonym_replacement("Is it in the drawer?".split(), 1, random.Random(0), lex)
    ['Is', 'it', 'in', 'the', 'bottom', 'drawer?']
"""

from __future__ import annotations

import random
import re
from collections.abc import Collection, Sequence

from findrl.perception.synonyms import SynonymSource

__all__ = [
    "DA_CUE_WORDS",
    "DEFAULT_STOP_WORDS",
    "EDA_STOP_WORDS",
    "augment",
    "random_deletion",
    "random_insertion",
    "random_swap",
    "synonym_replacement",
]


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


#: The stop-word list of the reference EDA implementation.
EDA_STOP_WORDS = _words(
    """i me my myself we our ours ourselves you your yours yourself yourselves he him his
    himself she her hers herself it its itself they them their theirs themselves what which who
    whom this that these those am is are was were be been being have has had having do does did
    doing a an the and but if or because as until while of at by for with about against between
    into through during before after above below to from up down in out on off over under again
    further then once here there when where why how all any both each few more most other some
    such no nor not only own same so than too very s t can will just don should now"""
)

#: Words that mark a dialogue act (answers, politeness, modal questions, contractions):
#: replacing "right" with WordNet's "rectify" would turn a reply-yes into noise.
DA_CUE_WORDS = _words(
    """yes yeah yep yup aye no nope nah not okay ok alright right correct wrong exactly
    indeed sure please thanks thank sorry hello hi hey well oh ah um erm uh mm hmm mm-hmm
    could would shall may might must can will i'm it's that's isn't aren't wasn't don't
    doesn't didn't can't won't couldn't wouldn't i'd i'll you're there's here's what's
    where's"""
)

DEFAULT_STOP_WORDS = EDA_STOP_WORDS | DA_CUE_WORDS

_AFFIX = re.compile(r"^(\W*)(.*?)(\W*)$", re.UNICODE)


def _split(token: str) -> tuple[str, str, str]:
    """(leading punctuation, core, trailing punctuation) of a token."""
    m = _AFFIX.match(token)
    assert m is not None  # the pattern matches every string
    return m.group(1), m.group(2), m.group(3)


def _core(token: str) -> str:
    return _split(token)[1].lower()


def _candidates(
    words: Sequence[str], synonyms: SynonymSource, stop_words: Collection[str]
) -> list[str]:
    """Distinct lower-case cores, in sentence order, that are no stop word and have synonyms."""
    out: dict[str, None] = {}
    for w in words:
        core = _core(w)
        if core and core not in stop_words and core not in out and synonyms.synonyms(core):
            out[core] = None
    return list(out)


def _cased(synonym: str, like: str) -> str:
    return synonym[:1].upper() + synonym[1:] if like[:1].isupper() else synonym


def synonym_replacement(
    words: Sequence[str],
    n: int,
    rng: random.Random,
    synonyms: SynonymSource,
    stop_words: Collection[str] = DEFAULT_STOP_WORDS,
) -> list[str]:
    """Replace up to ``n`` distinct non-stop words (every occurrence) by a random synonym.

    A multi-word synonym becomes several tokens; punctuation around the word is kept.
    """
    candidates = _candidates(words, synonyms, stop_words)
    rng.shuffle(candidates)
    chosen = {c: rng.choice(synonyms.synonyms(c)) for c in candidates[: max(n, 0)]}
    out: list[str] = []
    for w in words:
        pre, core, post = _split(w)
        syn = chosen.get(core.lower())
        out.extend(f"{pre}{_cased(syn, core)}{post}".split() if syn else [w])
    return out


def random_insertion(
    words: Sequence[str],
    n: int,
    rng: random.Random,
    synonyms: SynonymSource,
    stop_words: Collection[str] = DEFAULT_STOP_WORDS,
) -> list[str]:
    """Insert, ``n`` times, a synonym of a random non-stop word at a random position."""
    out = list(words)
    for _ in range(max(n, 0)):
        candidates = _candidates(out, synonyms, stop_words)
        if not candidates:
            break
        syn = rng.choice(synonyms.synonyms(rng.choice(candidates)))
        at = rng.randint(0, len(out))
        out[at:at] = syn.split()
    return out


def random_deletion(words: Sequence[str], p: float, rng: random.Random) -> list[str]:
    """Drop each word with probability ``p``; at least one word always stays."""
    if len(words) <= 1:
        return list(words)
    out = [w for w in words if rng.random() >= p]
    return out or [words[rng.randrange(len(words))]]


def random_swap(words: Sequence[str], n: int, rng: random.Random) -> list[str]:
    """Swap two random words, ``n`` times (the multiset of words is kept)."""
    out = list(words)
    if len(out) < 2:
        return out
    for _ in range(max(n, 0)):
        i = rng.randrange(len(out))
        j = i
        for _ in range(3):  # as the reference: a few tries at a different second index
            j = rng.randrange(len(out))
            if j != i:
                break
        out[i], out[j] = out[j], out[i]
    return out


def augment(
    sentence: str,
    rng: random.Random,
    n_aug: int = 4,
    alpha_sr: float = 0.1,
    alpha_ri: float = 0.1,
    alpha_rs: float = 0.1,
    p_rd: float = 0.1,
    synonyms: SynonymSource | None = None,
    stop_words: Collection[str] = DEFAULT_STOP_WORDS,
) -> list[str]:
    """Up to ``n_aug`` distinct new sentences made from ``sentence`` by the EDA operations.

    SR, RI and RS change ``max(1, int(alpha * n_words))`` words; RD drops each word with
    probability ``p_rd``. A rate of 0 turns its technique off; SR and RI are off without a
    synonym source. Sentences equal to the input or to one already made (ignoring case) are
    dropped, so a short sentence may give fewer than ``n_aug``.

    Raises:
        ValueError: a negative ``n_aug`` or a rate outside [0, 1].
    """
    if n_aug < 0:
        raise ValueError(f"n_aug = {n_aug!r}: expected >= 0")
    for name, rate in (
        ("alpha_sr", alpha_sr),
        ("alpha_ri", alpha_ri),
        ("alpha_rs", alpha_rs),
        ("p_rd", p_rd),
    ):
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"{name} = {rate!r}: expected a rate in [0, 1]")
    words = sentence.split()
    if not words or n_aug == 0:
        return []
    n = len(words)
    ops = []
    if synonyms is not None and alpha_sr > 0:
        k_sr = max(1, int(alpha_sr * n))
        ops.append(lambda: synonym_replacement(words, k_sr, rng, synonyms, stop_words))
    if synonyms is not None and alpha_ri > 0:
        k_ri = max(1, int(alpha_ri * n))
        ops.append(lambda: random_insertion(words, k_ri, rng, synonyms, stop_words))
    if alpha_rs > 0:
        k_rs = max(1, int(alpha_rs * n))
        ops.append(lambda: random_swap(words, k_rs, rng))
    if p_rd > 0:
        ops.append(lambda: random_deletion(words, p_rd, rng))
    if not ops:
        return []
    seen = {" ".join(words).lower()}
    out: list[str] = []
    # Several tries per wanted sentence: short sentences often give repeats.
    for attempt in range(4 * n_aug * len(ops)):
        new = " ".join(ops[attempt % len(ops)]())
        if new.lower() not in seen:
            seen.add(new.lower())
            out.append(new)
            if len(out) == n_aug:
                break
    return out
