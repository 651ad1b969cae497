# HEL's templates: the helper (a human in the corpus, the robot's words in a session:
# findrl/execution/text_generator.py speaks HEL's moves with them, without disfluencies).
#
# Layout: HEL action (findrl.task.HelAction) -> dialogue act -> its templates and options.
# Placeholders, the "!" and "+" markers and the options are those of eld.yaml (see its header).
# While HEL points, {the_l} may be "this drawer"; {ot} in verify_o and affirm is the object HEL
# shows (subject: o before ot).

# -- requests --------------------------------------------------------------------------
request_ot:
  # HEL may know the kind ("which cup?"): the subject counts as a kind only
  query_w:
    kind_only: true
    polite: true
    optional_weight: 0.3
    templates:
      - what are you looking for?
      - what can I get you?
      - what do you need?
      - what would you like?
      - what should I find?
      - which object do you want?
      - what is it you need?
      - what can I help you find?
      - what are we looking for?
      - what shall I get for you?
      - which {kind}?
      - which {kind} do you mean?
      - what colour is the {kind}?
      - which {kind} do you want?
  query_yn:
    kind_only: true
    polite: true
    optional_weight: 0.3
    templates:
      - do you need something?
      - can I help you?
      - are you looking for something?
      - is there something you need?
      - can I get you anything?
      - do you want me to find something?
      - should I look for something?
      - would you like something?
      - can I help you find something?
      - do you know what colour the {kind} is?
      - do you want a particular {kind}?
  instruct:
    kind_only: true
    polite: true
    optional_weight: 0.3
    templates:
      - "!tell me what you need"
      - "!let me know what you're looking for"
      - "!describe it to me"
      - "!tell me what to look for"
      - "!say what you want"
      - "!show me what you need"
      - I need to know what you're looking for.
      - "!tell me which {kind} you want"
      - "!describe the {kind} for me"

request_l:
  query_w:
    polite: true
    optional_weight: 0.4
    templates:
      - where should I look?
      - where do you keep it?
      - any idea where it is?
      - where is it?
      - where might it be?
      - where did you leave it?
      - where should I start?
      - where do you think it is?
      - where would it be?
      - where do you usually put it?
      - where is your {ot}?
      - where do you keep the {ot}?
      - where might the {ot} be?
      - where did you last see your {ot}?
  query_yn:
    polite: true
    optional_weight: 0.4
    templates:
      - do you know where it is?
      - can you tell me where it is?
      - do you remember where you put it?
      - any idea where it might be?
      - have you seen it anywhere?
      - is it in this room?
      - do you know where to look?
      - should I look somewhere in particular?
      - do you know where the {ot} is?
      - do you remember where you left the {ot}?
  instruct:
    polite: true
    optional_weight: 0.4
    templates:
      - "!tell me where to look"
      - "!show me where it is"
      - "!point me to where it might be"
      - "!tell me where it is"
      - "!point to where it is"
      - "!give me a hint where to look"
      - I need to know where to look.
      - "!tell me where the {ot} is"
      - "!show me where you keep the {ot}"

# -- verifications ---------------------------------------------------------------------
verify_ot:
  check:
    requires: [ot|o]
    subject: [ot, o]
    templates:
      - this kind of {kind}?
      - "{a_kind} like this one?"
      - you mean {a_colour} one like this?
      - like this?
      - something like this?
      - "{a_ot}, like this one?"
      - "{a_kind} like this?"
      - this kind of thing?
      - is it like this one?
      - you mean {a_ot} like this?
      - "{a_colour} one like this?"
      - the {ot}, like this?
      - "{a_ot}?"
  query_yn:
    requires: [ot|o]
    subject: [ot, o]
    templates:
      - is it {a_kind} like this?
      - are you looking for something like this?
      - do you mean {a_colour} one like this?
      - is this the kind of {kind} you mean?
      - do you want {a_ot} like this one?
      - is your {ot} like this one?
      - does it look like this?
      - is it this kind of {kind}?
      - something like this, {a_ot}?
      - is it {a_ot}?

verify_l:
  check:
    requires: [l]
    templates:
      - in here?
      - this {l}?
      - should I look {in_l}?
      - "{the_l}?"
      - "{in_l}?"
      - you mean {the_l}?
      - "{prep} this {l}?"
      - here, {in_l}?
      - this one, {the_l}?
      - "{the_l}, you said?"
      - "{in_l}, right?"
    deictic:
      - over here?
      - here?
      - this one?
      - "{prep} this one?"
      - this one here?
      - over here, {in_l}?
      - you mean this one?
      - here, {the_l}?
  query_yn:
    requires: [l]
    templates:
      - is it {in_l}?
      - should I check {the_l}?
      - do you want me to look {in_l}?
      - could it be {in_l}?
      - shall I look at {the_l}?
      - do you mean {the_l}?
      - is it here?
      - should I try {the_l}?
      - you think it's {in_l}?
      - is it {in_l}, then?
    deictic:
      - is it over here?
      - should I look here?
      - this one here?
      - do you mean this one?

verify_o:
  check:
    requires: [o|ot]
    subject: [o, ot]
    optional_weight: 0.3
    templates:
      - is this it?
      - this {ot}?
      - this one?
      - is this the one you want?
      - this one here?
      - you mean this {kind}?
      - the {ot}, this one?
      - this?
      - is this the {ot}?
      - this one, from {the_l}?
      - I found this {ot} {in_l}, is this it?
  query_yn:
    requires: [o|ot]
    subject: [o, ot]
    optional_weight: 0.3
    templates:
      - is this your {ot}?
      - is this the one you're looking for?
      - do you want this one?
      - is this what you need?
      - is this it?
      - is this the right {kind}?
      - do you mean this {ot}?
      - is it this one?
      - is this your {kind}?
      - I found this {in_l}, is it yours?
      - is this the {ot} from {the_l}?

# -- feedback --------------------------------------------------------------------------
acknowledge:
  acknowledge:
    optional_weight: 0.4
    templates:
      - okay.
      - alright, let me look.
      - got it.
      - sure.
      - okay, I'll have a look.
      - right.
      - understood.
      - alright.
      - okay, let me check.
      - sure thing.
      - will do.
      - okay, one moment.
      - mm-hmm.
      - okay, let me see.
      - okay, the {ot}.
      - got it, your {ot}.
      - alright, {a_ot}, let me look.
      - okay, I'll find your {ot}.
      - okay, {the_l}.
      - alright, I'll check {the_l}.
      - okay, let me look {in_l}.
      - sure, {the_l} then.
  align:
    templates:
      - okay?
      - alright?
      - is that okay?
      - let me check, okay?
      - one moment, okay?
      - ready?
      - shall I?
      - are you watching?
      - you see?
      - look here, okay?
      - can you see this?
      - okay, I'm looking, alright?

affirm:
  reply_y:
    subject: [o, ot]
    optional_weight: 0.3
    templates:
      - yes.
      - yeah.
      - yes, I have it.
      - yes, I do.
      - yep.
      - yes, that's right.
      - mm-hmm.
      - sure.
      - yes, it's here.
      - yes, there's {a_ot} {in_l}.
      - yes, I have the {ot}.
      - yes, {in_l}.
  state_y:
    subject: [o, ot]
    optional_weight: 0.4
    templates:
      - yes, I have it.
      - found it!
      - here it is.
      - I've got it.
      - there it is.
      - I see it.
      - here you go.
      - got it!
      - oh, here it is.
      - I found the {ot}!
      - here's your {ot}.
      - there's {a_ot} {in_l}.
      - I found it {in_l}.
      - here's the {ot}, it was {in_l}.

negate:
  reply_n:
    subject: [ot, o]
    optional_weight: 0.3
    templates:
      - no.
      - nope.
      - no, sorry.
      - no, I don't.
      - not really.
      - no, it isn't.
      - no, I don't think so.
      - no, not yet.
      - no, not {in_l}.
      - no, there's no {ot} here.
  state_n:
    subject: [ot, o]
    optional_weight: 0.5
    templates:
      - no, it's not in here.
      - it's not here.
      - I don't see it.
      - nothing in here.
      - it's empty.
      - no luck.
      - hmm, not here.
      - I can't see it anywhere.
      - I don't see it {in_l}.
      - it's not {in_l}.
      - there's nothing {in_l}.
      - "{the_l} is empty."
      - I can't find {a_ot} here.
      - no {ot} {in_l}, sorry.
      - I don't see your {ot}.
