# A home kitchen in the spirit of the ELDERLY-AT-HOME corpus: more locations and objects, and an
# ELD who lives there and usually knows where things are.
name: kitchen

locations:
  - {name: drawer,   kind: drawer,  synonyms: [top drawer, drawers],               position: [0.55, -0.60, 0.75]}
  - {name: cabinet,  kind: cabinet, synonyms: [cupboard, upper cabinet, cabinets], position: [0.65, -0.20, 1.40]}
  - {name: fridge,   kind: fridge,  synonyms: [refrigerator, icebox],              position: [0.70, 0.40, 0.90]}
  - {name: pantry,   kind: cabinet, synonyms: [larder, pantry cupboard],           position: [0.80, 0.75, 1.00]}
  - {name: counter,  kind: counter, synonyms: [countertop, worktop, kitchen counter], position: [0.55, 0.05, 0.90]}
  - {name: shelf,    kind: shelf,   synonyms: [shelves, wall shelf],               position: [0.75, -0.85, 1.50]}

object_kinds:
  - {name: mug,    synonyms: [cup, coffee mug, mugs]}
  - {name: bowl,   synonyms: [dish, bowls]}
  - {name: bottle, synonyms: [pill bottle, medicine bottle, bottles]}
  - {name: plate,  synonyms: [dish plate, plates]}
  - {name: spoon,  synonyms: [spoons, teaspoon]}

colours: [red, blue, white, green, black]

objects:
  - {kind: mug,    colour: red}
  - {kind: mug,    colour: blue}
  - {kind: mug,    colour: white}
  - {kind: bowl,   colour: white}
  - {kind: bowl,   colour: green}
  - {kind: bottle, colour: white}
  - {kind: bottle, colour: black}
  - {kind: plate,  colour: blue}
  - {kind: plate,  colour: white}
  - {kind: spoon,  colour: black}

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
  knows_location_prob: 0.8
