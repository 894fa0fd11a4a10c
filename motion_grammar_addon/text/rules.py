"""spaCy rules around the small English model, built from the lexicon (``lexicon.py``).

Three layers, all spaCy's own machinery:

1. Tokenizer special cases (``[norms]``): a word the small model misparses is shown to it
   with another word's NORM ("boxes out A4" parses like "blocks out A4"); hyphenated words
   ("double-teams") stay one token.
2. An ``attribute_ruler`` (``motion_grammar_tags``, before the lemmatizer): a lexicon verb
   in the third person tagged as a noun right after a character, a pronoun, "and", "then"
   or "who" ("Ivy shoots.", "... and curls") becomes a verb (``Token._.mg_retagged``), and a
   capitalised first word before it a proper noun ("Ivy" read as an adjective).
3. The ``motion_grammar_lexicon`` component (after the parser): a ``PhraseMatcher`` merges
   court places ("the top of the key", "the left wing") and role nouns ("the point guard")
   into one token each (``Token._.mg_place`` names the place), and a ``DependencyMatcher``
   marks light-verb phrases on their head verb (``Token._.mg_action``: "takes a shot" ->
   shoot, "lays it up" -> layup, "kicks it out" -> pass, "boxes out" -> block).
"""

from __future__ import annotations

import re
from typing import Any

from .lexicon import Lexicon

COMPONENT = "motion_grammar_lexicon"
TAGGER = "motion_grammar_tags"
PLAYER_ID_REGEX = r"^[A-Z]{1,2}\d{1,2}$"
SUBJECT_WORDS = ["and", "then", "who", "he", "she", "they", ",", "also", "immediately",
                 "quickly", "now", "finally"]


def _extensions() -> None:
    from spacy.tokens import Token
    for name, default in (("mg_retagged", False), ("mg_place", None), ("mg_action", None),
                          ("mg_role", None)):
        if not Token.has_extension(name):
            Token.set_extension(name, default=default)


def add_rules(nlp: Any, lexicon: Lexicon) -> Any:
    """Add the lexicon's rules to a loaded English pipeline (idempotent); returns ``nlp``."""
    _extensions()
    _register_factory()
    if COMPONENT in nlp.pipe_names:
        return nlp
    from spacy.symbols import NORM, ORTH
    for word, norm in lexicon.norms.items():
        for form in {word, word.capitalize()}:
            nlp.tokenizer.add_special_case(form, [{ORTH: form, NORM: norm}])
    ruler = nlp.add_pipe("attribute_ruler", name=TAGGER, before="lemmatizer")
    forms = sorted(lexicon.verb_forms() | {w for w in lexicon.norms if w.endswith("s")})
    verb = {"LOWER": {"IN": forms}, "POS": {"IN": ["NOUN", "PROPN", "ADJ", "ADV"]}}
    before = [{"LOWER": {"IN": SUBJECT_WORDS}}, {"TEXT": {"REGEX": PLAYER_ID_REGEX}},
              {"POS": "PROPN"}, {"LOWER": {"IN": sorted(lexicon.roles)}},
              {"IS_SENT_START": True, "IS_TITLE": True, "POS": {"IN": ["ADJ", "NOUN"]}}]
    as_verb = {"POS": "VERB", "TAG": "VBZ", "_": {"mg_retagged": True}}
    ruler.add([[b, verb] for b in before], as_verb, index=1)
    # "D1 and D2 trap him": a base form between a name and its object
    base = {"LOWER": {"IN": sorted({v.split()[0] for v in [*lexicon.verbs, *lexicon.retag]})},
            "POS": {"IN": ["NOUN", "PROPN", "ADJ"]}}
    objects = [{"LOWER": {"IN": ["him", "her", "them", "it", "the", "a"]}},
               {"TEXT": {"REGEX": PLAYER_ID_REGEX}}, {"POS": "PROPN"}]   # "... trap A1"
    ruler.add([[subject, base, obj] for subject in ({"TEXT": {"REGEX": PLAYER_ID_REGEX}},
                                                    {"POS": "PROPN"}) for obj in objects],
              as_verb, index=1)
    ruler.add([[{"IS_SENT_START": True, "IS_TITLE": True, "POS": {"IN": ["ADJ", "NOUN"]}},
                verb]], {"POS": "PROPN", "TAG": "NNP"}, index=0)
    _name_rules(ruler, lexicon, forms)
    nlp.add_pipe(COMPONENT, last=True, config={})
    nlp.get_pipe(COMPONENT).setup(nlp, lexicon)
    return nlp


# Capitalised nouns at a sentence's start that are no names ("Defense rotates.").
COMMON_TITLE_NOUNS = ["ball", "defense", "offense", "team", "play", "coach", "guard",
                      "forward", "center", "centre", "defender", "defenders", "player",
                      "players", "shooter", "everyone", "everybody", "nobody", "somebody",
                      "shot", "pass", "screen", "pick", "teammate", "opponent", "referee",
                      "man", "woman", "boy", "girl"]


def _name_rules(ruler: Any, lexicon: Lexicon, forms: list[str]) -> None:
    """Names the small model does not know ("Pia", "Omar" read as nouns or verbs): a
    capitalised word inside a sentence is a proper noun (English capitalises little
    else), and so is a capitalised subject noun opening a sentence unless it is a common
    word of the game (a role, a verb, "Defense")."""
    not_names = sorted({w.lower() for w in [*COMMON_TITLE_NOUNS, *lexicon.roles, *forms,
                                            *lexicon.verbs]
                        for w in w.split()} | {w for n in lexicon.place_names()
                                               for w in n.split()})
    name = {"POS": "PROPN", "TAG": "NNP"}
    # "Tomás", "Lucía": any title-case word of letters, not only ASCII ones
    word = {"IS_TITLE": True, "IS_ALPHA": True, "LENGTH": {">": 1},
            "LOWER": {"NOT_IN": not_names}}
    ruler.add([[{**word, "IS_SENT_START": False,
                 "POS": {"IN": ["NOUN", "VERB", "ADJ", "ADV"]}}],
               [{**word, "IS_SENT_START": True, "POS": {"IN": ["NOUN", "ADJ"]},
                 "DEP": "nsubj"}],                   # "Dee catches it": "Dee" an adjective
               # "Tomás dribbles to the left wing.": read as an adjective of the verb
               [{**word, "IS_SENT_START": True, "POS": "ADJ", "DEP": "amod"},
                {"POS": "VERB"}]], name)


class LexiconComponent:
    """Merges places and role nouns, marks light-verb phrases (see the module docstring)."""

    def __init__(self) -> None:
        self.phrases = None
        self.phrase_actions: dict[str, str] = {}
        self.dependencies = None

    def setup(self, nlp: Any, lexicon: Lexicon) -> None:
        from spacy.matcher import DependencyMatcher, PhraseMatcher
        self.phrases = PhraseMatcher(nlp.vocab, attr="LOWER")
        names = lexicon.place_names()
        self.phrases.add("PLACE", [nlp.make_doc(n) for n in names])
        roles = [r for r in lexicon.roles if " " in r or "-" in r]
        self.phrases.add("ROLE", [nlp.make_doc(r) for r in roles])
        self.dependencies = DependencyMatcher(nlp.vocab)
        for k, phrase in enumerate(lexicon.phrases):
            key = f"PHRASE_{k}"
            pattern = [{"RIGHT_ID": "head", "RIGHT_ATTRS": {"LEMMA": {"IN": list(phrase.heads)}}}]
            for j, alternatives in enumerate(phrase.deps):
                pattern.append({"LEFT_ID": "head", "REL_OP": ">>" if phrase.within else ">",
                                "RIGHT_ID": f"dep{j}",
                                "RIGHT_ATTRS": {"LOWER": {"IN": list(alternatives)}}})
            self.dependencies.add(key, [pattern])
            self.phrase_actions[key] = phrase.action

    def __call__(self, doc: Any) -> Any:
        matches = self.phrases(doc)
        spans = []
        vocab = doc.vocab
        for match_id, start, end in matches:
            label = vocab.strings[match_id]
            span = doc[start:end]
            spans.append((label, span))
        from spacy.util import filter_spans
        kept = filter_spans([span for _l, span in spans])
        labels = {(s.start, s.end): label for label, s in spans}
        kept = [s for s in kept if len(s) > 1 or labels[(s.start, s.end)] == "PLACE"]
        with doc.retokenize() as retokenizer:
            for span in kept:
                if len(span) > 1:
                    root = span.root
                    role = labels[(span.start, span.end)] == "ROLE"
                    retokenizer.merge(span, attrs={"LEMMA": span.text.lower(),
                                                   "POS": "NOUN" if role else root.pos_,
                                                   "TAG": "NN" if role else root.tag_})
        by_offset = {t.idx: t for t in doc}      # merging moved the token indices
        for span in kept:
            token = by_offset[span.start_char]
            if labels[(span.start, span.end)] == "PLACE" and token.pos_ in {"NOUN", "PROPN",
                                                                            "ADJ", "ADV",
                                                                            "NUM"}:
                token._.mg_place = re.sub(r"[\s\-]+", " ", token.text.lower())
            elif labels[(span.start, span.end)] == "ROLE":
                token._.mg_role = token.text.lower()
        for match_id, token_ids in self.dependencies(doc):
            head = doc[token_ids[0]]
            if head.pos_ in {"VERB", "AUX"} or head._.mg_retagged or head.dep_ == "ROOT":
                head._.mg_action = self.phrase_actions[vocab.strings[match_id]]
        return doc


def _register_factory() -> None:
    from spacy.language import Language
    if not Language.has_factory(COMPONENT):
        Language.factory(COMPONENT, func=lambda nlp, name: LexiconComponent())
