# Extra training phrases of the DA classifier only (perception.da.phrases: builtin); never part
# of the synthetic corpus, so the user simulator and the RL figures do not see them.
# Read and checked by findrl/perception/da_phrases.py (the format is in its docstring).
# Written by hand, apart from findrl/data/eld_utterances_independent.tsv and the dev set
# (tests/test_da_phrases.py checks that none of their lines is among the expanded phrases).
# Placeholders: {ot} an object ("red mug"), {kind}, {colour}, {l} a location word.
groups:
  # ---------------------------------------------------------------- none: fillers, non-answers
  - action: none
    da: none
    after: [none, request_ot, request_l, acknowledge]
    texts:
      - "erm"
      - "hm"
      - "uhm"
      - "well"
      - "so"
      - "um, well"
      - "uh, let me think"
      - "hang on"
      - "wait"
      - "just a sec"
      - "give me a minute"
      - "one second"
      - "let me see"
      - "oh"
      - "ah"
      - "well, um"
      - "so, um"
      - "uh, hmm"
      - "where was i"
      - "what was it again"
      - "what else"
      - "how do i put it"
      - "sorry?"
      - "pardon?"
  - action: none
    da: reply_w
    after: [request_l, request_ot]
    texts:
      - "i dunno"
      - "no clue"
      - "no idea, sorry"
      - "i've no idea"
      - "i don't remember"
      - "i forget"
      - "i forgot"
      - "not sure"
      - "i'm not really sure"
      - "no idea where"
      - "can't say"
      - "i couldn't tell you"
      - "beats me"
      - "i have no clue"
      - "i really don't know"
      - "search me"
      - "who knows"
      - "your guess is as good as mine"
      - "haven't got a clue"
      - "it could be anywhere"
      - "anywhere really"
      - "i'm not certain"
      - "i wish i knew"
      - "sorry, i don't know"
      - "i don't recall"
      - "no, i don't know where"
      - "it slipped my mind"
  # ---------------------------------------------------------------- none: wh-questions to the robot
  # query_w: no ELD action of find_study allows it, so it is learned here only (da_phrases.py:
  # a DA no ELD action allows goes with action none); perception perceives it as action none.
  - action: none
    da: query_w
    after: [none, request_ot, request_l, verify_ot, verify_l, verify_o, acknowledge, negate, affirm]
    texts:
      - "what do you see?"
      - "what's that?"
      - "which one is that?"
      - "what's in there?"
      - "how many are there?"
      - "what are you holding?"
      - "why?"
      - "what?"
      - "what now?"
      - "what's next?"
      - "what are you looking at?"
      - "which place is that?"
      - "how does this work?"
      - "what's inside?"
      - "what can you see in there?"
      - "what did you find?"
      - "what have you found?"
      - "which one have you got?"
      - "which {kind} is that?"
      - "what colour is it?"
      - "where are you?"
      - "where have you been looking?"
      - "where's that?"
      - "where should i look?"
      - "where do you think it is?"
      - "where would it be?"
      - "where is it then?"
      - "where else?"
      - "which places have you tried?"
      - "which ones did you check?"
      - "how many did you find?"
      - "how long will this take?"
      - "how do you know?"
      - "why that one?"
      - "why there?"
      - "who put it there?"
      - "when did you look there?"
      - "what was that?"
      - "what's on the {l}?"
      - "what do you mean?"
      - "what did you just do?"
      - "what happens now?"
      - "what's that you've got?"
      - "which is which?"
      - "so what is it?"
      - "what's that thing?"
      - "what else is there?"
      - "whose is that?"
      - "what do you need to know?"
      - "which way?"
      - "how many of them have you got?"
      - "what's the {l} like?"
      - "where did that come from?"
  # ---------------------------------------------------------------- give_ot
  - action: give_ot
    da: instruct
    after: [none, acknowledge, negate, request_ot]
    texts:
      - "find the {ot}"
      - "find my {ot}"
      - "fetch me the {ot}"
      - "grab the {ot}"
      - "bring the {ot}"
      - "i'd like the {ot}"
      - "i'd like my {ot} please"
      - "could you find the {ot}"
      - "can you fetch my {ot} please"
      - "would you get the {ot} for me"
      - "please bring the {ot}"
      - "look for the {ot}"
      - "look for my {ot} please"
      - "search for the {ot}"
      - "help me find the {ot}"
      - "i'm looking for my {ot}"
      - "i need to find my {ot}"
      - "i lost my {ot}"
      - "i can't find my {ot}"
      - "where's my {ot}"
      - "my {ot}"
      - "it's the {ot}"
      - "a {colour} one"
      - "the {kind}"
      - "my {colour} {kind}"
      - "a {kind}, the {colour} one"
      - "um, the {ot}"
      - "okay, now the {ot}"
      - "now get the {ot}"
      - "next the {ot} please"
      - "then find the {ot}"
      - "find a {colour} {kind}"
      - "hey robot, find the {ot}"
      - "robot, get my {ot}"
      - "teh {ot} please"
      - "the {colour} {kind} pls"
      - "i'm after the {ot}"
      - "can i have the {ot}"
      - "get the {colour} one"
      - "not the {ot}, the other {kind}"
  - action: give_ot
    da: query_yn
    after: [none, acknowledge, negate]
    texts:
      - "can you find the {ot}?"
      - "could you get me the {ot}?"
      - "would you fetch my {ot}?"
      - "can you see a {kind}?"
      - "do you see the {ot}?"
      - "can you see my {ot}?"
      - "have you seen my {ot}?"
      - "have you got the {ot}?"
      - "do you know where my {ot} is?"
      - "did you find the {ot}?"
      - "any sign of the {ot}?"
      - "is the {ot} around?"
      - "will you look for the {ot}?"
      - "could you help me find my {ot}?"
      - "is there a {colour} one?"
  - action: give_ot
    da: check
    after: [none, acknowledge, verify_ot, verify_o]
    texts:
      - "that's the {ot}, right?"
      - "you know it's the {ot}, yes?"
      - "the {colour} one, right?"
      - "you have the {ot}, don't you?"
      - "it's the {ot}, isn't it?"
      - "that's a {kind}, isn't it?"
      - "you mean the {ot}?"
      - "you're holding the {ot}, right?"
      - "so that's the {colour} one?"
      - "that's my {kind}, right?"
      - "you did get the {colour} {kind}, yeah?"
      - "the {kind} is {colour}, you know that?"
      - "it's {colour}, right?"
  - action: give_ot
    da: explain
    after: [none, acknowledge, negate, request_ot]
    texts:
      - "i think it was the {ot}"
      - "i had my {ot} earlier"
      - "my {ot} is missing"
      - "i was using the {ot} yesterday"
      - "i lost the {ot} somewhere"
      - "it's the {colour} {kind} my daughter gave me"
      - "the {ot} is the one i use every day"
      - "i remember it was {colour}"
      - "it was a {kind}, i'm pretty sure"
      - "it should be the {ot}"
      - "i usually drink from the {ot}"
      - "the {ot} belongs to me"
      - "my son left his {ot} somewhere"
      - "i think it was {colour}"
      - "i've misplaced my {ot}"
      - "i was playing with the {ot}"
      - "it's my favourite {kind}, the {colour} one"
      - "i had a {ot} last week"
  # ---------------------------------------------------------------- give_l
  - action: give_l
    da: instruct
    after: [none, acknowledge, negate, verify_l, verify_o]
    texts:
      - "check in the {l}"
      - "try the {l} please"
      - "try looking in the {l}"
      - "go to the {l}"
      - "go check the {l}"
      - "then try the {l}"
      - "what about the {l}"
      - "maybe look in the {l}"
      - "the {l}, have a look there"
      - "look in the {l} instead"
      - "could you look in the {l}"
      - "can you check the {l} please"
      - "please search the {l}"
      - "okay, try the {l}"
      - "go look at the {l}"
      - "check teh {l}"
  - action: give_l
    da: reply_w
    after: [request_l]
    texts:
      - "in the {l}"
      - "the {l}"
      - "on the {l}"
      - "maybe the {l}"
      - "probably in the {l}"
      - "i think the {l}"
      - "the {l}, i guess"
      - "somewhere in the {l}"
      - "it's in the {l}"
      - "it's on the {l}"
      - "it should be in the {l}"
      - "inside the {l}"
      - "on top of the {l}"
      - "the {l} i'd say"
      - "umm the {l}"
      - "perhaps the {l}"
      - "the {l} most likely"
      - "try the {l}"
  - action: give_l
    da: query_yn
    after: [none, acknowledge, negate]
    texts:
      - "is it in the {l}?"
      - "did you check the {l}?"
      - "have you tried the {l}?"
      - "can you look in the {l}?"
      - "could you check the {l}?"
      - "what about the {l}?"
      - "might it be in the {l}?"
      - "is there anything in the {l}?"
      - "will you try the {l}?"
  - action: give_l
    da: check
    after: [none, acknowledge, verify_l]
    texts:
      - "that's the {l}, right?"
      - "you looked in the {l}, didn't you?"
      - "you checked the {l}, right?"
      - "you're at the {l} now?"
      - "you opened the {l}, yeah?"
      - "so you're looking in the {l}?"
      - "the {l}, right?"
      - "is that the {l}?"
  - action: give_l
    da: explain
    after: [none, acknowledge, negate, request_l]
    texts:
      - "i usually keep things in the {l}"
      - "i always put stuff on the {l}"
      - "i think i left it in the {l}"
      - "i may have put it on the {l}"
      - "i remember putting it in the {l}"
      - "last time it was in the {l}"
      - "i was near the {l} earlier"
      - "i tidied the {l} this morning"
      - "my wife keeps things in the {l}"
      - "it's often in the {l}"
      - "i put things in the {l} sometimes"
      - "i think i saw it in the {l}"
      - "it used to be on the {l}"
      - "i keep that sort of thing in the {l}"
      - "i believe it's in the {l}"
      - "i guess i left it on the {l}"
  # ---------------------------------------------------------------- give_ot_l
  - action: give_ot_l
    da: instruct
    after: [none, acknowledge, negate]
    texts:
      - "bring the {ot} from the {l}"
      - "find the {ot} in the {l}"
      - "the {ot} is in the {l}, get it"
      - "fetch my {ot} from the {l}"
      - "grab the {ot} on the {l}"
      - "check the {l} for the {ot}"
      - "search the {l} for my {ot}"
      - "the {ot} in the {l} please"
      - "i need the {ot}, look in the {l}"
  - action: give_ot_l
    da: query_yn
    after: [none, acknowledge, negate]
    texts:
      - "can you get the {ot} from the {l}?"
      - "did you see the {ot} in the {l}?"
      - "could the {ot} be in the {l}?"
      - "have you checked the {l} for the {ot}?"
  - action: give_ot_l
    da: explain
    after: [none, acknowledge, negate]
    texts:
      - "i think the {ot} is in the {l}"
      - "i left the {ot} in the {l}"
      - "i put my {ot} on the {l} last night"
      - "the {ot} is probably in the {l}"
      - "i'm fairly sure the {ot} is on the {l}"
      - "i usually keep the {ot} in the {l}"
      - "the {ot} might be in the {l}"
      - "i remember the {ot} was in the {l}"
      - "my {ot} should be on the {l}"
  # ---------------------------------------------------------------- acknowledge
  - action: acknowledge
    da: acknowledge
    after: [acknowledge, negate, affirm, request_l, request_ot, none]
    texts:
      - "okay"
      - "okay okay"
      - "ok then"
      - "okey"
      - "okie"
      - "k"
      - "kk"
      - "alright then"
      - "all right"
      - "right right"
      - "i see"
      - "ah i see"
      - "oh i see"
      - "understood"
      - "got it, thanks"
      - "gotcha"
      - "sure thing"
      - "sure, go ahead"
      - "fine by me"
      - "that's fine"
      - "that's okay"
      - "no problem"
      - "no worries"
      - "great"
      - "good good"
      - "nice"
      - "thank you"
      - "cheers"
      - "mm"
      - "mm okay"
      - "uh huh"
      - "hmm okay"
      - "oh okay then"
      - "ah alright"
      - "ok, carry on"
      - "carry on"
      - "go ahead"
      - "keep going"
      - "fair enough"
      - "makes sense"
      - "noted"
      - "yes okay"
      - "okay, thank you"
      - "sounds good"
      - "very well"
      - "oh right"
      - "ah"
      - "oh, okay"
      - "i see, okay"
      - "cool beans"
      - "very good"
      - "lovely"
      - "perfect, carry on"
      - "super"
      - "okay, i understand"
  - action: acknowledge
    da: align
    after: [none, acknowledge, negate, affirm]
    texts:
      - "you following?"
      - "are you with me?"
      - "with me?"
      - "did you get that?"
      - "do you get it?"
      - "you get me?"
      - "make sense?"
      - "clear?"
      - "is that okay?"
      - "ok with you?"
      - "alright?"
      - "right?"
      - "understand?"
      - "you understand?"
      - "did you understand?"
      - "do you follow?"
      - "are you listening?"
      - "you there?"
      - "are you still there?"
      - "ready?"
      - "shall we go on?"
      - "can we continue?"
      - "you see what i mean?"
      - "does that help?"
  # ---------------------------------------------------------------- affirm
  - action: affirm
    da: reply_y
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "yes"
      - "yes!"
      - "yes yes"
      - "yeah"
      - "yea"
      - "yup, that one"
      - "ya"
      - "aye"
      - "sure, yes"
      - "yes, that one"
      - "correct!"
      - "exactly"
      - "exactly right"
      - "definitely"
      - "of course"
      - "indeed"
      - "right, yes"
      - "yes, right"
      - "oh yes, that's right"
      - "yes, that's the one"
      - "yes it's there"
      - "yes, in there"
      - "yes, that's my {kind}"
      - "yeah, that's it"
      - "yep, got it"
      - "that's correct"
      - "spot on"
      - "bingo"
      - "yes, well done"
      - "affirmative"
      - "you got it"
      - "yes, thank you"
      - "right"
      - "okay yes"
      - "ok, yes"
      - "yess"
      - "yeah, right one"
  - action: affirm
    da: state_y
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "that's my {kind}"
      - "that's what i wanted"
      - "that's exactly it"
      - "that's the {kind} i meant"
      - "there it is!"
      - "there's my {kind}"
      - "this is it"
      - "this is the one"
      - "it's that one"
      - "that one's mine"
      - "that's the place"
      - "that's where it is"
      - "it's in there"
      - "it's there"
      - "you've found it"
      - "great, you found it"
      - "that's it, well done"
      - "oh, that's it"
      - "that is it"
      - "that's the {colour} one i meant"
      - "it's the right {kind}"
      - "that's the correct one"
      - "that one, yes, that's it"
      - "perfect, that's the one"
  - action: affirm
    da: instruct
    after: [verify_o, verify_ot]
    texts:
      - "bring it to me"
      - "bring it here"
      - "give it to me"
      - "hand it over"
      - "hand it to me please"
      - "pass it to me"
      - "take it"
      - "grab it"
      - "bring that over"
      - "give me that one"
      - "yes, give it here"
      - "bring it over here please"
      - "pick it up"
      - "that one, bring it"
      - "fetch it for me"
      - "yeah, hand it over"
  # ---------------------------------------------------------------- negate
  - action: negate
    da: reply_n
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "no"
      - "no!"
      - "nah, sorry"
      - "no, sorry"
      - "no, it isn't"
      - "no it is not"
      - "not at all"
      - "no, not really"
      - "absolutely not"
      - "definitely not"
      - "certainly not"
      - "i don't think so"
      - "don't think so"
      - "no way"
      - "not quite"
      - "no, wrong"
      - "nope, wrong"
      - "no, that's wrong"
      - "oh no"
      - "no, not there"
      - "no, not that"
      - "no, sorry, it isn't"
      - "not this one"
      - "no, that's not right"
      - "nope"
      - "not really, no"
  - action: negate
    da: state_n
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "that's not my {kind}"
      - "that's not the one"
      - "that's the wrong {kind}"
      - "wrong {kind}"
      - "that isn't it"
      - "it's not that one"
      - "it's not there"
      - "it isn't in there"
      - "that's not what i want"
      - "that's not what i meant"
      - "that's the wrong one"
      - "not the right one"
      - "not mine"
      - "that's not the right place"
      - "it's not in that one"
      - "that's a different {kind}"
      - "that's not {colour}"
      - "it's the wrong colour"
      - "it's not the {colour} one"
      - "not that"
  - action: negate
    da: instruct
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "put that back"
      - "put it away"
      - "close it"
      - "close it again"
      - "shut it"
      - "keep searching"
      - "keep looking please"
      - "look somewhere else"
      - "try somewhere else"
      - "try another one"
      - "try a different place"
      - "look elsewhere"
      - "try again"
      - "put it down"
      - "leave it"
      - "drop it"
      - "don't take that"
      - "go on looking"
      - "look again"
      - "check another place"
      - "search elsewhere"
  - action: negate
    da: clarify
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "no, a different one"
      - "not that one, the other"
      - "no, i meant the other {kind}"
      - "not that colour"
      - "no, not that {kind}"
      - "no, another {kind}"
      - "not this {kind}, the other one"
      - "no, i mean a different one"
      - "the other one, not that"
      - "no, the one next to it"
      - "no, the other colour"
      - "no, i said a different {kind}"
      - "not that, i meant the other one"
      - "no, not the {colour} one"
      - "wrong one, i meant the other"
      - "no, i wanted another one"
  # ---------------------------------------------------------------- more variety (second pass)
  - action: none
    da: none
    after: [none, request_ot, request_l, acknowledge, negate]
    texts:
      - "just a moment"
      - "a moment please"
      - "wait, wait"
      - "give me a second"
      - "hang on a minute"
      - "uh, sorry"
      - "oops"
      - "whoops"
      - "hmm, good question"
      - "let me think about it"
      - "i need to think"
      - "um, so"
      - "ah, um"
      - "mm, well"
      - "now then"
      - "oh my"
      - "goodness me"
      - "oh gosh"
      - "dear me"
      - "blimey"
      - "right, um"
      - "let me see, um"
      - "uh, wait a moment"
      - "mmm, let me think"
      - "er, well"
      - "hmm, now"
      - "oh, um"
      - "oh no, hmm"
      - "so, where were we"
      - "anyway"
  - action: none
    da: reply_w
    after: [request_l, request_ot]
    texts:
      - "not a clue, sorry"
      - "no idea at all"
      - "i really can't remember"
      - "i just don't know"
      - "honestly, no idea"
      - "i can't recall"
      - "i'm drawing a blank"
      - "no, i can't remember"
      - "that i don't know"
      - "i'm afraid i don't know"
      - "i can't think where"
      - "if only i knew"
  - action: give_ot
    da: explain
    after: [none, acknowledge, negate, request_ot]
    texts:
      - "it's the {colour} one i had yesterday"
      - "it's the {kind} i always use"
      - "my grandson was playing with the {ot}"
      - "i'm missing a {kind}"
      - "it was {colour}, i think"
      - "i keep losing the {ot}"
      - "i had it this afternoon, the {ot}"
      - "the {kind} i want is {colour}"
      - "i think it's the {colour} {kind} that's gone"
      - "someone took my {ot}"
      - "i used the {ot} for my tea"
      - "i'm sure it was a {kind}"
  - action: give_ot
    da: check
    after: [none, acknowledge, verify_ot, verify_o, request_ot]
    texts:
      - "you're looking for the {ot}, yes?"
      - "you know which {kind}, right?"
      - "the {ot}, you got that?"
      - "you'll get the {colour} one, right?"
      - "i said {colour}, didn't i?"
      - "you heard {colour}, yes?"
      - "you know it's a {kind}, don't you?"
      - "we're after the {ot}, right?"
      - "you understood the {ot}, yeah?"
      - "the {colour} {kind}, is that what you heard?"
  - action: give_ot
    da: query_yn
    after: [none, acknowledge, negate]
    texts:
      - "can you look for a {colour} {kind}?"
      - "could you find my {kind}?"
      - "is the {ot} here?"
      - "do you know the {ot}?"
      - "would you bring me the {ot}?"
      - "can you get my {colour} {kind}?"
      - "will you find the {ot} for me?"
  - action: give_l
    da: explain
    after: [none, acknowledge, negate, request_l]
    texts:
      - "things usually end up on the {l}"
      - "i often put my things in the {l}"
      - "i think i had it near the {l}"
      - "i was tidying the {l} earlier"
      - "it might be in the {l}, i'm not sure"
      - "i could have left it on the {l}"
      - "i normally keep it in the {l}"
      - "my daughter sometimes puts things in the {l}"
      - "the {l} is where i put stuff"
      - "i have a feeling it's in the {l}"
      - "perhaps i put it in the {l}"
      - "i seem to remember the {l}"
  - action: give_l
    da: check
    after: [none, acknowledge, verify_l, negate]
    texts:
      - "you tried the {l} already, right?"
      - "you haven't checked the {l}, have you?"
      - "that's the {l} you're opening, yes?"
      - "we did the {l} already, didn't we?"
      - "you know where the {l} is, right?"
      - "you've been to the {l}, haven't you?"
      - "the {l} is empty, right?"
  - action: give_l
    da: query_yn
    after: [none, acknowledge, negate]
    texts:
      - "could you try the {l}?"
      - "is it maybe in the {l}?"
      - "did you look on the {l}?"
      - "have you been to the {l}?"
      - "would you check the {l}?"
      - "is there something on the {l}?"
      - "any luck in the {l}?"
  - action: give_l
    da: instruct
    after: [none, acknowledge, negate, verify_l, verify_o]
    texts:
      - "look over by the {l}"
      - "have a look on the {l}"
      - "next, the {l}"
      - "search in the {l}"
      - "try looking on the {l}"
      - "please look in the {l}"
      - "look inside the {l}"
  - action: give_l
    da: reply_w
    after: [request_l]
    texts:
      - "i'd say the {l}"
      - "the {l}, probably"
      - "in the {l}, i believe"
      - "on the {l}, i think"
      - "the {l} perhaps"
      - "i guess the {l}"
      - "likely the {l}"
      - "the {l}, i'm fairly sure"
      - "it's probably on the {l}"
  - action: acknowledge
    da: acknowledge
    after: [acknowledge, negate, affirm, request_l, request_ot, none]
    texts:
      - "oh, right"
      - "ah, okay then"
      - "okay, fine"
      - "alright, alright"
      - "i see, i see"
      - "ahh okay"
      - "mm right"
      - "right, got it"
      - "okay, go on"
      - "sure, carry on"
      - "fine, go ahead"
      - "good, thank you"
      - "ok, understood"
      - "that's alright"
      - "oh well"
      - "never mind"
      - "ah well"
      - "that's a shame"
      - "pity"
      - "ok, no problem"
      - "okay, that's fine"
      - "mm hm"
      - "hmm, i see"
      - "oh dear, okay"
  - action: acknowledge
    da: align
    after: [none, acknowledge, negate, affirm, request_l, request_ot]
    texts:
      - "do you see what i mean?"
      - "have you got that?"
      - "is that understood?"
      - "are you following me?"
      - "you with me so far?"
      - "okay so far?"
      - "following so far?"
      - "did that make sense?"
      - "can you follow that?"
      - "are we clear?"
      - "everything clear?"
      - "all good?"
      - "good so far?"
      - "are you okay?"
      - "hello?"
      - "robot?"
  - action: affirm
    da: reply_y
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "oh yes"
      - "yes, definitely"
      - "yes, that's correct"
      - "yeah, correct"
      - "yes, exactly that"
      - "yep, that's right"
      - "yes, it's that one"
      - "yeah, that one"
      - "mhm, yes"
      - "yes, you got it"
      - "certainly"
      - "it is, yes"
      - "yes sir"
      - "yes, that's where"
  - action: affirm
    da: state_y
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "that's it exactly"
      - "that's the very one"
      - "that's my one"
      - "that's where it was"
      - "yes, it was in there"
      - "there it is, great"
      - "you've got the right one"
      - "it's the one you're holding"
      - "that's the {kind} i lost"
      - "oh, there it is"
      - "that's exactly what i lost"
      - "that looks like mine"
  - action: negate
    da: reply_n
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "sadly no"
      - "no, not quite"
      - "nope, not it"
      - "nah"
      - "no, sorry, no"
      - "no, it's not that"
      - "i'm afraid not"
      - "no, wrong again"
      - "nope, try again"
      - "no, that's not it at all"
  - action: negate
    da: state_n
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "that's not the {kind} i meant"
      - "that's not what i'm looking for"
      - "it's not the right colour"
      - "that's somebody else's"
      - "that's not the right {kind}"
      - "this isn't it"
      - "that's not where it is"
      - "the colour's wrong"
      - "it's the wrong place"
      - "that one isn't it"
  - action: negate
    da: instruct
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "put it back please"
      - "put it back where it was"
      - "close the door again"
      - "no, keep looking"
      - "look somewhere different"
      - "try the next place"
      - "keep on searching"
      - "don't bring that"
      - "leave it there"
      - "put that one down"
  - action: negate
    da: clarify
    after: [verify_ot, verify_l, verify_o]
    texts:
      - "no, the other {kind}"
      - "no, i said another colour"
      - "not that one, a different {kind}"
      - "no, i meant a different colour"
      - "no, the one i said"
      - "that's the wrong colour, the other one"
      - "no, i mean the other one"
      - "no, not this, another one"
