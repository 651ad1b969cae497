# Words the grammar's rules need besides the task config's own (its object kinds, colours,
# locations and their synonyms are in conf/task/*.yaml).

# Location kinds (findrl.task.LocationKind) whose things are *in* them: "in the drawer".
# The others are surfaces: "on the shelf".
in_location_kinds: [drawer, cabinet, fridge, basket]

# Verbs that double their last consonant before -ing in a polite frame
# ("would you mind getting ...?"); the others just add -ing, after dropping a final e ("having").
doubling_verbs: [get, grab, let, put, shut, stop]
