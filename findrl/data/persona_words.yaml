# How the held-out personas word their moves in a session (findrl/interaction/persona_words.py).
#
# The personas (findrl/participants/personas.py) are people unlike the corpus' ELD: the words
# of those whose point is their wording are written here, apart from the corpus grammar
# (findrl/data/grammar/), which the robot's DA classifier is trained on. Keep them apart: a
# phrase copied into the grammar is no longer a test of how perception holds up.
#
# Layout: style (a phrase list) -> ELD action (findrl.task.EldAction) -> dialogue act -> its
# templates. The gold DA of a move is the key its template was drawn from, so wording and DA
# agree; a task must allow each (action, DA) used here.
#
# Placeholders: {ot} the object said ("red cup", or the kind alone when the O_T is a kind),
# {kind} "cup", {colour} "red", {l} "drawer", {the_l} "the drawer", {in_l} "in the drawer" /
# "on the shelf", {target} the object meant, {wrong} the object wrongly said (a correction).
# A template that starts with "{" is written in quotes. Order matters: draws are by position.

# Everyday wording of the rational ELD, for the personas that do not use the grammar.
plain:
  give_ot:
    instruct:
      - I'm after the {ot}.
      - the {ot}, please.
      - I'd like the {ot}.
      - I want my {ot}, please.
      - it's the {ot} I need.
      - fetch the {ot} for me, please.
      - I'm trying to find the {ot}.
    query_yn:
      - can you find the {ot} for me?
      - would you get me the {ot}?
      - could you look for my {ot}?
    explain:
      - I need the {ot} for my tea.
      - I've mislaid the {ot}.
  give_l:
    instruct:
      - try {the_l}.
      - have a look {in_l}.
      - look {in_l}, please.
      - I'd look {in_l}.
      - it'll be {in_l}.
    query_yn:
      - is it {in_l}?
      - how about {the_l}?
      - did you check {the_l}?
    explain:
      - I often leave things {in_l}.
      - things like that go {in_l}.
  give_ot_l:
    instruct:
      - the {ot}, look {in_l}.
      - I want the {ot}, try {the_l}.
      - the {ot} should be {in_l}.
    query_yn:
      - is the {ot} {in_l}?
      - could you check {the_l} for the {ot}?
  affirm:
    reply_y:
      - yes, please.
      - yes, that's right.
      - yes.
      - yeah, that's it.
    state_y:
      - that's the one I want.
      - that's it, thank you.
      - that's mine.
  negate:
    reply_n:
      - no.
      - no, that's not right.
      - no, sorry.
      - no, I want the {ot}.
      - no, the {ot}.
      - no, try {the_l}.
      - no, look {in_l}.
    state_n:
      - that's not the one.
      - that's not what I want.
      - not that one.
  acknowledge:
    acknowledge:
      - okay.
      - alright.
      - fine.
      - okay, thank you.
      - sure, go ahead.
  none:
    reply_w:
      - I don't know.
      - no idea.

# One or two words an utterance.
terse:
  give_ot:
    instruct:
      - "{ot}."
      - "{ot}!"
      - "{colour} {kind}."
    query_yn:
      - "{ot}?"
  give_l:
    instruct:
      - "{l}."
      - the {l}.
      - "{l}!"
    query_yn:
      - "{l}?"
  affirm:
    reply_y:
      - yes.
      - yep.
      - yeah.
      - right.
    state_y:
      - that's it.
  negate:
    reply_n:
      - no.
      - nope.
      - no, {colour}.
      - no, {l}.
      - "{l}."
    state_n:
      - not that.
      - wrong one.
  acknowledge:
    acknowledge:
      - okay.
      - ok.
      - mm.
      - sure.
      - fine.
  none:
    reply_w:
      - dunno.
      - no idea.
      - not sure.

# The kind without its colour.
vague_ot:
  give_ot:
    instruct:
      - a {kind}.
      - I want a {kind}.
      - the {kind}, you know.
      - my {kind}, please.
      - I need a {kind}, the one I always use.
      - get me that {kind}.
    query_yn:
      - can you find a {kind} for me?
      - have you got a {kind}?

# The object said in full after a vague mention, when asked.
vague_specific:
  give_ot:
    instruct:
      - oh, the {colour} {kind}.
      - the {colour} {kind}, sorry.
      - the {ot}.
  negate:
    reply_n:
      - no, the {colour} {kind}.
      - not that, the {ot}.

# A place by pointing and a deictic word, never its name.
vague_l:
  give_l:
    instruct:
      - over there.
      - there.
      - it's over there.
      - somewhere over there.
      - that one.
      - there, that one.
      - look there.
    query_yn:
      - over there?
      - that one?
  negate:
    reply_n:
      - no, over there.
      - no, that one.
      - not there, there.

# Hedged, unsure answers.
unsure:
  none:
    reply_w:
      - I don't know.
      - not sure.
      - hmm, I really couldn't say.
      - I've forgotten, sorry.
      - no idea, I'm afraid.
      - I'm not sure, to be honest.
      - hmm, I can't tell.
  give_l:
    reply_w:
      - "{in_l}, I think, but I'm not sure."
      - perhaps {the_l}? I don't really know.
      - "{the_l}, maybe."
    query_yn:
      - maybe {in_l}?
      - could be {in_l}?
      - "{the_l}, perhaps?"

# Repeating the request, annoyed.
impatient:
  give_ot:
    instruct:
      - I said the {ot}!
      - the {ot}, I told you already.
      - come on, the {ot}!
      - how many times, the {ot}!
      - the {ot}! Please hurry up.
  give_l:
    instruct:
      - I told you, {in_l}!
      - "{in_l}! Go on."
      - just look {in_l}, will you?
  give_ot_l:
    instruct:
      - the {ot}! {in_l}!
      - look, the {ot}, {in_l}. Hurry up.
      - "I told you: the {ot}, {in_l}."

# Confusion at a "yes" / "no" that answers nothing (negate: clarify, no slots).
confused_no:
  negate:
    clarify:
      - what do you mean, no?
      - no what? I haven't asked you anything.
      - no? what's that supposed to mean?
      - sorry, no to what?
  give_ot:
    query_yn:
      - what do you mean, no? Can you find the {ot}?
    explain:
      - no? I asked you for the {ot}.
      - why no? I only want the {ot}.

confused_yes:
  negate:
    clarify:
      - yes what?
      - what do you mean, yes?
      - yes? I didn't ask you anything.
      - sorry, yes to what?
  give_ot:
    query_yn:
      - yes what? Will you find the {ot}?
    explain:
      - yes? I asked you for the {ot}.

# The literal person repeating its request as it was.
repeat:
  give_ot:
    instruct:
      - I said the {ot}.
      - the {ot}, like I said.
  give_l:
    instruct:
      - I said {in_l}.
      - "{in_l}, like I said."
  give_ot_l:
    instruct:
      - I said the {ot}, {in_l}.

# Coming up to the robot without saying what for.
greeting:
  acknowledge:
    acknowledge:
      - hello.
      - hi.
      - hello there.
      - hi, hello.

# A verification of something not said yet.
not_told:
  give_ot:
    explain:
      - I haven't told you yet. I want the {ot}.
      - how would you know? I haven't said. It's the {ot}.
      - wait, I haven't told you what yet. The {ot}.
  give_l:
    explain:
      - I haven't told you where yet. Try {the_l}.
      - I haven't said where. Look {in_l}.

# A correction of its own wrong colour.
self_correct:
  negate:
    clarify:
      - no wait, the {colour} one.
      - sorry, I mean the {ot}.
      - hang on, I meant the {ot}.
      - "wait, I got that wrong: it's the {ot}."
      - oh no, not the {wrong}, the {ot}.
      - oh, that's my mistake, I meant the {ot}.

# A change of mind.
change:
  give_ot:
    instruct:
      - actually, I'd rather have the {ot}.
      - "oh, wait, I've changed my mind: the {ot} instead."
      - on second thought, I want the {ot}.
    query_yn:
      - forget that one, can you get me the {ot}?

# Everything at once, in a correction.
over_informative:
  negate:
    reply_n:
      - no, I want the {ot}, it's {in_l}.
      - no, the {ot}, and it should be {in_l}.
      - no, it's the {ot} I want, try {the_l}.
