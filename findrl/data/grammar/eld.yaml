# ELD's templates: the person who wants an object (the paper's elderly person).
#
# Layout: ELD action (findrl.task.EldAction) -> dialogue act -> its templates and options.
# The corpus grammar (findrl/corpus/grammar.py) picks one template of the move's (action, DA)
# that fits the slots the move has, fills its placeholders and adds the variation of real
# talk (synonyms, ellipsis, fillers, false starts, openers: see frames.yaml).
#
# A template is one line of text with placeholders:
#   {ot} "red cup" (or "red one" once the kind was said; the kind alone for a bare kind)
#   {a_ot} "a red cup"   {kind} "cup"   {a_kind} "a cup"   {kinds} "cups"
#   {colour} "red"   {a_colour} "a red" (these two need an object, not a bare kind)
#   {l} "drawer"   {the_l} "the drawer" (or "that drawer" while pointing)
#   {in_l} "in the drawer" / "on the shelf"   {prep} "in" / "on"
# A leading "!" marks an imperative verb phrase, which gets a request frame ("get me the
# {ot}" -> "could you get me the red cup?"); write it in quotes ("!..."), without final
# punctuation. A leading "+" marks a statement that may take ", please" (questions always may).
# Quote a template that starts with a special character ({ [ ! & * ' " ...) or that YAML would
# read as something else (yes, no, a number); the loader says so where it does.
#
# Options of an (action, DA), all optional except templates:
#   templates:  the plain templates (order matters: the seeded corpus draws by position)
#   deictic:    used instead (with GrammarStyle.deixis_prob) while the speaker points
#   requires:   slots the move cannot be worded without: ot, l, o, or "ot|o" (either)
#   subject:    which given slot the ot-placeholders speak of, in order of preference
#   kind_only:  the subject counts as a kind only (a full object name is ignored)
#   polite:     a request: politeness frames and ", please" may be drawn
#   leads:      phrases put before an imperative ("yes," -> "yes, give it to me"); "" = none
#   optional_weight: how often a template that speaks of an optional slot the move has is
#               preferred over one that does not (default 0.7)

# -- the object type -------------------------------------------------------------------
give_ot:
  instruct:
    requires: [ot]
    polite: true
    templates:
      - +I need my {ot}.
      - +I need the {ot}.
      - +I want my {ot}.
      - +I'd like the {ot}.
      - I could use my {ot}.
      - I'm looking for my {ot}.
      - I'm looking for {a_ot}.
      - +I want {a_ot}.
      - +my {ot}.
      - +the {ot}.
      - the {ot} is what I need.
      - it's my {ot} I want.
      - +I'd like my {ot} now.
      - +I need {a_ot}.
      - I'm after my {ot}.
      - "!get me the {ot}"
      - "!get me my {ot}"
      - "!find my {ot}"
      - "!bring me the {ot}"
      - "!fetch my {ot} for me"
      - "!look for my {ot}"
      - "!grab me the {ot}"
      - "!help me find my {ot}"
      - "!find me {a_ot}"
  query_yn:
    requires: [ot]
    polite: true
    templates:
      - could you find me the {ot}?
      - can you get my {ot}?
      - can you find my {ot}?
      - have you seen my {ot}?
      - do you see my {ot} anywhere?
      - can you help me find my {ot}?
      - would you look for my {ot}?
      - could you get me {a_ot}?
      - is there {a_ot} somewhere?
      - do you know where my {ot} is?
      - can you bring me the {ot}?
      - have you got my {ot}?
      - could you look for the {ot}?
      - the {ot}?
      - any chance you could find my {ot}?
  check:
    requires: [ot]
    templates:
      - it's the {ot}, you know?
      - the {ot}, right?
      - my {ot}, you know the one?
      - you know my {ot}?
      - you remember my {ot}?
      - the {ot}, okay?
      - I mean the {ot}, yes?
      - it's {a_ot}, you see?
      - the {ot}?
      - my {ot}, you know which one I mean?
      - you know, the {ot}?
      - it's my {ot}, isn't it?
  explain:
    requires: [ot]
    templates:
      - I'm looking for the {ot}, the one I always use.
      - I've lost my {ot} somewhere.
      - I can't find my {ot} anywhere.
      - I'm looking for my {ot}, I had it this morning.
      - my {ot} has gone missing.
      - I had my {ot} yesterday and now it's gone.
      - my grandson gave me {a_ot} and now I can't find it.
      - I use my {ot} every day, so I need it.
      - I want the {ot} because the other is dirty.
      - it's {a_ot}, I've had it for years.
      - the {ot} is my favourite.
      - I keep all my {kinds} together, but the {colour} one is missing.
      - I'm trying to find my {ot}, it was a present.
      - the {ot} is mine, the others belong to my daughter.

# -- the location ----------------------------------------------------------------------
give_l:
  instruct:
    requires: [l]
    polite: true
    templates:
      - it's {in_l}.
      - it should be {in_l}.
      - it's probably {in_l}.
      - "{in_l}."
      - I think it's {in_l}.
      - I put it {in_l}.
      - you'll find it {in_l}.
      - it must be {in_l}.
      - "{the_l}."
      - "!look {in_l}"
      - "!try {the_l}"
      - "!check {the_l}"
      - "!have a look {in_l}"
      - "!go to {the_l}"
      - "!look {in_l} first"
    deictic:
      - it's over there.
      - over there.
      - "{prep} that one."
      - there.
      - over there, {in_l}.
      - it's {prep} that one there.
      - that one over there.
      - it's {in_l}, over there.
      - somewhere over there.
      - right there.
      - there, {the_l}.
      - "!look over there"
      - "!try that one"
      - "!check that one there"
  query_yn:
    requires: [l]
    templates:
      - could it be {in_l}?
      - maybe {in_l}?
      - is it {in_l}?
      - have you tried {the_l}?
      - did you look {in_l}?
      - what about {the_l}?
      - "{the_l}?"
      - might it be {in_l}?
      - could you check {the_l}?
      - have you looked {in_l}?
      - is it not {in_l}?
    deictic:
      - could it be over there?
      - maybe {prep} that one?
      - what about that one over there?
      - is it over there?
      - that one there?
  check:
    requires: [l]
    templates:
      - "{the_l}, right?"
      - it's {in_l}, isn't it?
      - "{in_l}, right?"
      - you know {the_l}?
      - "{the_l}, yes?"
      - "{in_l}, you see?"
      - "{the_l}?"
      - you know, {in_l}?
      - it's {in_l}, you know?
      - you see {the_l}?
    deictic:
      - that one there, right?
      - over there, you see?
      - "{prep} that one, you know?"
  reply_w:
    requires: [l]
    templates:
      - "{in_l} I think."
      - "{in_l}."
      - probably {in_l}.
      - I'd say {in_l}.
      - it's {in_l}.
      - "{the_l}, I think."
      - maybe {in_l}.
      - I believe it's {in_l}.
      - "{in_l}, most likely."
      - try {the_l}.
      - "{in_l}, I'm fairly sure."
    deictic:
      - over there I think.
      - "{prep} that one."
      - there, I think.
      - over there, {in_l}.
  explain:
    requires: [l]
    templates:
      - I usually keep it {in_l}.
      - I always put it {in_l}.
      - last time I saw it, it was {in_l}.
      - I think I left it {in_l} yesterday.
      - we keep things like that {in_l}.
      - it normally goes {in_l}.
      - I think my daughter put it {in_l}.
      - I remember putting it {in_l}.
      - that sort of thing usually ends up {in_l}.
      - it lives {in_l}, usually.
    deictic:
      - I usually keep it over there, {in_l}.
      - it normally goes over there.

# -- both in one move -------------------------------------------------------------------
give_ot_l:
  instruct:
    requires: [ot, l]
    polite: true
    templates:
      - the {ot}, it's {in_l}.
      - "{in_l} there should be {a_ot}."
      - +I need the {ot} from {the_l}.
      - my {ot} is {in_l}.
      - there's {a_ot} {in_l}, I want that.
      - I'm looking for my {ot}, it's probably {in_l}.
      - I want the {ot}, it should be {in_l}.
      - +the {ot} {in_l}.
      - I'd like my {ot}, I think it's {in_l}.
      - "!get me the {ot} from {the_l}"
      - "!look {in_l} for my {ot}"
      - "!check {the_l} for the {ot}"
      - "!bring me my {ot}, it's {in_l}"
      - "!find my {ot}, it's {in_l}"
    deictic:
      - the {ot}, over there.
      - my {ot} is over there.
      - I want the {ot} from that one there.
      - there's {a_ot} over there, {in_l}.
      - the {ot}, it's {prep} that one.
      - "!get me the {ot} from over there"
  query_yn:
    requires: [ot, l]
    polite: true
    templates:
      - could you get me the {ot} from {the_l}?
      - is my {ot} {in_l}?
      - can you see {a_ot} {in_l}?
      - is there {a_ot} {in_l}?
      - maybe the {ot} is {in_l}?
      - could the {ot} be {in_l}?
      - can you check {the_l} for my {ot}?
      - did you look for the {ot} {in_l}?
      - have you seen my {ot} {in_l}?
    deictic:
      - is my {ot} over there?
      - could the {ot} be {prep} that one?
  explain:
    requires: [ot, l]
    templates:
      - I keep my {ot} {in_l}.
      - the {ot} is usually {in_l}.
      - I always put my {ot} {in_l}.
      - I'm looking for the {ot}, I usually keep it {in_l}.
      - I left my {ot} {in_l} this morning.
      - I keep all my {kinds} {in_l}, so the {colour} one should be there too.
      - my {ot} normally lives {in_l}.
      - last time I had my {ot}, I put it {in_l}.
    deictic:
      - I keep my {ot} over there, {in_l}.

# -- feedback --------------------------------------------------------------------------
acknowledge:
  # after HEL's statements and actions; the last ones are the short forms people use to
  # let the helper go on
  acknowledge:
    templates:
      - okay.
      - mm-hmm.
      - alright.
      - sure.
      - right.
      - okay, good.
      - yes, okay.
      - fine.
      - uh-huh.
      - good.
      - okay then.
      - alright then.
      - I see.
      - okay, yes.
      - go on.
      - go ahead.
      - okay, go on.
      - carry on.
      - yes, go on.
      - mm.
      - okay, thank you.
      - thank you.
      - lovely.
      - right, good.
      - oh, I see.
      - ah, okay.
      - alright, go ahead.
      - okay, fine.
      - hmm, okay.
      - that's fine.
      - good, go on.
      - fair enough.
      - oh dear, okay.
      - never mind, go on.
  align:
    templates:
      - okay?
      - you see?
      - you know?
      - alright?
      - got it?
      - understand?
      - right?
      - is that clear?
      - are you with me?
      - you follow?
      - okay, yes?
      - you see what I mean?
      - do you follow me?
      - make sense?
      - with me so far?
      - clear?
      - you get it?
      - can you hear me alright?
      - are you paying attention?
      - have you got that?
      - does that help?
      - can you see where I mean?

affirm:
  reply_y:
    optional_weight: 0.35
    templates:
      - yes.
      - yeah.
      - yep, that's it.
      - yes, that's right.
      - mm-hmm, yes.
      - that's right.
      - correct.
      - yes, exactly.
      - yeah, that one.
      - uh-huh.
      - yes!
      - yes, the {ot}.
      - yeah, my {ot}.
      - yes, {in_l}.
      - yes, {the_l}.
  state_y:
    optional_weight: 0.4
    templates:
      - that's the one.
      - that's it!
      - there it is.
      - oh, there it is!
      - you found it!
      - that's exactly what I wanted.
      - that's mine.
      - lovely, that's the one.
      - yes, that's it.
      - that's the one I meant.
      - yes, that's my {ot}!
      - that's it, that's my {ot}.
      - there's my {ot}!
      - oh, my {ot}, lovely.
  # imperatives after a yes-lead: "yes, give it to me"
  instruct:
    polite: true
    leads: ["yes,", "yeah,", "that's it,", "good,", "yes yes,", "perfect,", ""]
    optional_weight: 0.2
    templates:
      - "!give it to me"
      - "!bring it here"
      - "!hand it over"
      - "!pass it to me"
      - "!bring it over here"
      - "!give me that one"
      - "!bring that one over"
      - +yes, I'll take that one.
      - +I'll have that one.
      - "!bring me the {ot}"

negate:
  # a location on ELD's negation is the correction: where to look instead
  state_n:
    optional_weight: 0.4
    templates:
      - that's not it.
      - not that one.
      - that's not the one.
      - no, that's not mine.
      - that's the wrong one.
      - it's not that one.
      - that's not what I'm looking for.
      - no, that's not it.
      - that isn't it.
      - that's not my {ot}.
      - that's not it, I want the {ot}.
      - not there, it's {in_l}.
      - that's the wrong place, try {the_l}.
  reply_n:
    optional_weight: 0.6
    templates:
      - no.
      - nope.
      - no, not there.
      - no, sorry.
      - not really.
      - no, it isn't.
      - no, I don't think so.
      - nah.
      - no no.
      - no, not that.
      - no, the {ot}.
      - no, I want the {ot}.
      - no, my {ot}.
      - no, I meant {the_l}.
      - no, {in_l}.
      - no, try {the_l}.
  # imperatives after a no-lead: "no, put it back"
  instruct:
    polite: true
    leads: ["no,", "no no,", "not that one,", "nope,", "that's not it,", ""]
    templates:
      - "!put it back"
      - "!look somewhere else"
      - "!try another place"
      - "!put that back"
      - "!try somewhere else"
      - "!look again"
      - keep looking.
      - "!try {the_l}"
      - "!look {in_l}"
      - "!get me the {ot}"
      - "!look for the {ot}"
      - "!check {the_l}"
  clarify:
    templates:
      - no, that's not what I meant.
      - I said the other one.
      - no, the other one, I mean.
      - that's not what I said.
      - sorry, I meant a different one.
      - not quite, the other one.
      - no, I meant something else.
      - no, that's not the one I mean.
      - no, I was talking about the other one.
      - you've got the wrong idea, I meant another one.
      - no, not what I asked for, the other one.
      - no no, I said the {ot}.
      - I meant the {ot}.
      - not that, the {ot}.
      - sorry, I meant the {ot}.
      - I mean the {ot}, not that one.
      - I said {the_l}.
      - no, I meant {the_l}.
      - I said {in_l}, not there.

# -- no action: not knowing -------------------------------------------------------------
none:
  # "I don't know": ELD cannot say where the object is
  reply_w:
    templates:
      - I don't know.
      - hmm, I'm not sure.
      - I can't remember.
      - no idea.
      - I'm not sure where it is.
      - I don't remember where I put it.
      - who knows.
      - hmm, let me think.
      - I really don't know.
      - maybe somewhere around here?
      - I've no idea, sorry.
      - goodness, I can't recall.
      - not sure.
      - I haven't a clue.
      - I wish I knew.
      - no idea at all.
      - I've forgotten.
      - couldn't tell you.
      - sorry, I don't know where.
