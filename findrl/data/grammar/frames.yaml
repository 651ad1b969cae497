# The phrases the grammar puts around a template, for both speakers.
#
# Prefixes (fillers, openers, polite prefixes, leads in eld.yaml/hel.yaml) are written without
# their trailing space: the grammar puts one space between a prefix and the utterance.
# Order matters: the seeded corpus draws by position.

# Request frames around an imperative verb phrase: {vp} "get me the red cup", {ving} its
# gerund "getting me the red cup". A request without politeness takes a plain frame; with
# politeness (GrammarStyle.politeness_prob, only where the (action, DA) is polite) a polite one.
# A plain frame listed twice is drawn twice as often.
request_frames:
  plain:
    - "{vp}."
    - "{vp}."
    - "{vp}."
    - "{vp}!"
    - just {vp}.
    - can you {vp}?
  polite:
    - please {vp}.
    - "{vp}, please."
    - could you {vp}?
    - could you {vp}, please?
    - would you {vp}?
    - would you mind {ving}?
    - can you {vp}, please?
    - if you could {vp}, that would be lovely.
    - do you mind {ving}?
    - would you be so kind as to {vp}?

# Put in front of an utterance with GrammarStyle.filler_prob (not before the same word).
fillers:
  - um,
  - uh,
  - well,
  - so
  - okay so
  - hmm,
  - erm,
  - oh,
  - ah,
  - uhm,
  - so, um,

# Put in front of the trial's first move (GrammarStyle.opener_prob).
openers:
  ELD:
    - hi,
    - hello,
    - excuse me,
    - hey,
    - hi there,
    - oh good, you're here.
    - can you help me?
    - hello there,
    - ah, there you are.
  HEL:
    - hi,
    - hello,
    - hi there,
    - hello there,
    - okay,

# HEL's politeness on a request that is not an imperative ("sorry, where should I look?").
hel_polite_prefixes:
  - sorry,
  - excuse me,
  - so,

# False starts that swap the opening words: when an utterance starts with the key (a whole
# word or words, any case), the speaker first says the value and breaks off:
# "could you look ..." -> "can you- could you look ...". (Other false starts cut a word.)
false_starts:
  could you: can you
  can you: could you
  would you: could you
  I need: I want
  I want: I need
  the: my
  my: the
  where: what
  what: where
  is this: is it
  look: check
  it's: it was
  I'm looking: I'm after
