# Carrying an object: Hyun 2017, figure 3.2 (section 3.2.2). A character walks to an object,
# picks it up, carries it, puts it down and walks on. Format: docs/grammar-format.md.
grammar carry

start actor S

nonterminals S W P B
terminals walk pickup carry putdown
objects object

S -> W P W          # walk to the object, handle it, walk on to the target
W -> ε | walk W     # any number of walking steps
P -> pickup B putdown
B -> ε | carry B    # any number of carrying steps

# the character can pick the object up only facing it and within 50 cm of it
rule pickup: dir(object), dist(object, <= 50cm)
