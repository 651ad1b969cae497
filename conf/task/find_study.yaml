# The paper's user-study room (§5.2): a drawer, a shelf and a cabinet; red/green/yellow cups and
# red/green/yellow/white balls. Participants knew the room but not where each object was.
name: find_study

locations:
  - {name: drawer,  kind: drawer,  synonyms: [drawers, bottom drawer],       position: [0.60, -0.45, 0.35]}
  - {name: shelf,   kind: shelf,   synonyms: [shelves, bookshelf, rack],     position: [0.75, 0.00, 0.90]}
  - {name: cabinet, kind: cabinet, synonyms: [cupboard, closet, cabinets],   position: [0.60, 0.45, 0.50]}

object_kinds:
  - {name: cup,  synonyms: [mug, cups, mugs, glass]}
  - {name: ball, synonyms: [balls, ballie]}

colours: [red, green, yellow, white]

objects:
  - {kind: cup,  colour: red}
  - {kind: cup,  colour: green}
  - {kind: cup,  colour: yellow}
  - {kind: ball, colour: red}
  - {kind: ball, colour: green}
  - {kind: ball, colour: yellow}
  - {kind: ball, colour: white}

# Index = position: the published expert table's DA indices (1 instruct, 2 acknowledge,
# 3 query, 4 check, 6 reply-yes, 7 reply-no, 11/12 yes/no statements) fit this order.
dialogue_acts: [none, instruct, acknowledge, query_w, check, query_yn, reply_y, reply_n,
                reply_w, explain, clarify, state_y, state_n, align]

hel_actions:
  - {name: none,        das: [none]}
  - {name: request_ot,  das: [query_w, query_yn, instruct]}
  - {name: request_l,   das: [query_w, query_yn, instruct]}
  - {name: verify_ot,   das: [check, query_yn], ho: hold_up, ho_target: object, requires: [ot]}
  - {name: verify_l,    das: [check, query_yn], pointing: location, ho: open, ho_target: location, requires: [l]}
  - {name: verify_o,    das: [check, query_yn], ho: take_out_show, ho_target: object, requires: [ot, l]}
  - {name: acknowledge, das: [acknowledge, align]}
  - {name: affirm,      das: [reply_y, state_y]}
  - {name: negate,      das: [reply_n, state_n]}

eld_actions:
  - {name: none,        das: [none, reply_w]}
  - {name: give_ot,     das: [instruct, query_yn, check, explain]}
  - {name: give_l,      das: [instruct, query_yn, check, reply_w, explain, none], pointing: location}
  - {name: give_ot_l,   das: [instruct, query_yn, explain], pointing: location}
  - {name: acknowledge, das: [acknowledge, align]}
  - {name: affirm,      das: [reply_y, state_y, instruct]}
  - {name: negate,      das: [state_n, reply_n, instruct, clarify]}

eld:
  knows_location_prob: 0.0
