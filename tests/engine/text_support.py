"""What the script reader makes of a text, per character: shared by the text tests."""

from __future__ import annotations

from motion_grammar_addon.text import extract_script
from motion_grammar_addon.text.staging import choose_labels


def terminal_labels(text: str, mapper) -> dict[str, list[str]]:
    """Each character's terminals in story order: the mapper's first choice for an action, the
    verb of a passive one (only catches are kept of those)."""
    parsed = extract_script(text)
    labels = choose_labels(parsed, mapper)
    return {c.name: [labels[(c.name, k)][0] if not a.passive else a.verb
                     for k, a in enumerate(c.actions) if not a.passive or a.verb == "catch"]
            for c in parsed.characters}
