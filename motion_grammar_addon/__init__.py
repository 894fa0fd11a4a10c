"""Motion Grammar engine: motion data, BVH, action library, grammar, tactics, synthesis.

Pure Python + numpy. Never imports ``bpy``; usable as ``python -m motion_grammar_addon``.
torch, spaCy and gensim are imported lazily by the modules that need them.
"""

__version__ = "0.1.0"
