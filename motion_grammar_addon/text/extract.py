"""Dependency parse -> per-character action chains (thesis 5.2-5.3).

spaCy gives tokens, lemmas, POS and dependencies; this module reads who does what to whom and
where: subjects (``nsubj``, inherited along ``conj``/``xcomp``, ``who`` of a relative clause),
objects (``dobj``/``dative``; the receiver of a transferred ball), prepositional targets
(``prep`` + ``pobj``) and temporal words. Parser mistakes are survived and reported: a verb
tagged as a noun inside a verb chain is read as a verb, a pronoun with no antecedent or a
sentence without a verb becomes a ``Problem`` and the rest still animates.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from typing import Any, Iterable

from ..errors import TextError
from .model import ParsedScript, Problem, ScriptAction, ScriptCharacter, Target
from .nlp import load_pipeline

log = logging.getLogger(__name__)

PLAYER_ID = re.compile(r"^[A-Z]{1,2}\d{1,2}$")
# Nouns that name a person when used with a determiner ("the guard passes ...").
PERSON_NOUNS = frozenset("""
guard forward center centre defender attacker player shooter passer receiver screener
point-guard man woman boy girl child kid coach teammate opponent referee friend stranger
waiter waitress customer driver officer teacher student doctor nurse actor hero villain
thief cop soldier dancer runner walker king queen robot
""".split())
SUBJECT_PRONOUNS = {"he", "she", "i", "you", "we"}
OBJECT_PRONOUNS = {"him", "her", "me", "us"}
GROUP_PRONOUNS = {"they", "them"}
THING_PRONOUNS = {"it", "this", "that"}
# Verbs that only carry another verb ("tries to shoot", "starts running").
LIGHT_VERBS = frozenset({"try", "start", "begin", "decide", "want", "continue", "keep",
                         "attempt", "manage", "seem", "need", "plan", "go"})
# Verbs whose direct object is a thing handed over; the "to" character receives it.
TRANSFER_VERBS = frozenset({"pass", "throw", "toss", "hand", "give", "feed", "lob", "bounce",
                            "dish", "kick", "flip", "send", "deliver", "return", "swing"})
# The passive side of an interaction, by the active verb's lemma.
PASSIVE_COUNTERPART = {"pass": "catch", "throw": "catch", "toss": "catch", "hand": "catch",
                       "give": "catch", "feed": "catch", "lob": "catch", "bounce": "catch",
                       "dish": "catch", "flip": "catch", "send": "catch", "deliver": "catch",
                       "swing": "catch", "screen": "push"}
# Contact verbs: the object's side is the verb's participle ("punched", thesis 5.2).
CONTACT_VERBS = frozenset({"push", "shove", "punch", "hit", "kick", "bump", "tackle", "grab",
                           "slap", "touch", "hug", "pull", "strike", "knock"})
# Verbs the small parser often tags as plural nouns ("... and shoots.", "A3 screens D2").
MOTION_VERBS = frozenset("""
shoot pass dribble run walk jog sprint screen block guard mark push shove feint fake pivot cut
drive catch receive throw toss dunk score jump turn spin stop move step hold stand wait lay
carry pick put kick punch hit chase follow bump touch defend rebound post set dash hop skip
""".split())
TEMPORAL_WORDS = frozenset({"then", "while", "after", "before", "meanwhile", "when", "as",
                            "afterwards", "finally", "first", "next", "later", "until",
                            "once", "simultaneously"})
# Prepositions that can govern a whole clause ("after A3 screens D2").
CLAUSE_PREPS = frozenset({"after", "before", "while", "until", "during", "since"})
# "sets a screen", "takes a shot": the noun is the action.
SUPPORT_VERBS = frozenset({"set", "take", "make", "attempt", "do", "throw", "give", "try"})
ACTION_NOUNS = {"screen": "screen", "shot": "shoot", "jumper": "shoot", "layup": "layup",
                "pass": "pass", "dunk": "dunk", "feint": "feint", "fake": "fake", "pick": "screen",
                "cut": "cut", "dribble": "dribble", "step": "step", "turn": "turn",
                "walk": "walk", "run": "run", "jump": "jump", "block": "block"}
NOT_CHARACTER_NOUNS = frozenset({"ball", "basket", "rim", "hoop", "court", "line", "corner"})


@dataclass
class _Mention:
    name: str
    is_group: bool = False
    members: tuple[str, ...] = ()


@dataclass
class _State:
    characters: dict[str, ScriptCharacter] = field(default_factory=dict)
    recent: list[str] = field(default_factory=list)      # most recent last
    last_subjects: list[str] = field(default_factory=list)
    last_group: tuple[str, ...] = ()                      # the last plural subject
    objects: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

    def mention(self, name: str) -> None:
        self.characters.setdefault(name, ScriptCharacter(name))
        if name in self.recent:
            self.recent.remove(name)
        self.recent.append(name)


def extract_script(text: str, nlp: Any | None = None,
                   known_characters: Iterable[str] = ()) -> ParsedScript:
    """Read ``text`` into action chains. ``known_characters`` are names that always count as
    characters (for example the players already in a Blender scene)."""
    if not text or not text.strip():
        raise TextError("the script is empty", hint="write at least one sentence with a verb, "
                        "e.g. 'A1 passes the ball to A2.'")
    nlp = nlp or load_pipeline()
    doc = nlp(text)
    known = {k for k in known_characters}
    state = _State()
    sentences: list[str] = []
    for s_index, sent in enumerate(doc.sents):
        sentences.append(sent.text.strip())
        _read_sentence(sent, s_index, state, known)
    characters = [state.characters[n] for n in state.characters]
    for character in characters:
        character.actions.sort(key=lambda a: (a.sentence, a.order))
    return ParsedScript(sentences=sentences, characters=characters,
                        problems=state.problems, objects=list(dict.fromkeys(state.objects)))


# --------------------------------------------------------------------------- sentences
def _read_sentence(sent: Any, s_index: int, state: _State, known: set[str]) -> None:
    repaired = {t.i for t in sent if _is_verbish_noun(t, known)}
    verbs = [t for t in sent if t.i in repaired or _is_verb(t)]
    verbs = [v for v in verbs if not _is_light_verb(v)]
    for t in sent:
        if t.i in repaired:
            state.problems.append(Problem(s_index, t.text,
                                          "tagged as a noun by the parser; read as a verb"))
    if not verbs:
        root = sent.root
        word = root.text if root.pos_ in {"NOUN", "PROPN"} and root.tag_ in {"NNS", "NNP"} \
            else ""
        read_as = f" (the parser read '{word}' as a noun; reword it, e.g. a simpler verb)" \
            if word else ""
        state.problems.append(Problem(s_index, word, f"no verb found in '{sent.text.strip()}'"
                                      f"{read_as}; nothing is animated for it"))
        return
    action_ids = {v.i for v in verbs}
    order = _verb_order(verbs, action_ids)
    subjects: dict[int, _Mention] = {}
    for verb in sorted(verbs, key=lambda v: v.i):
        if verb.i in repaired:
            subject = _subject_of_repaired(verb, sent, subjects, state, s_index, known)
        else:
            subject = _subject_of(verb, state, s_index, known, subjects)
        if subject is None:
            state.problems.append(Problem(s_index, verb.text,
                                          "no character does this; name who does it"))
            continue
        subjects[verb.i] = subject
        members = subject.members if subject.is_group else (subject.name,)
        if subject.is_group:
            state.last_group = tuple(members)
        for name in members:
            state.mention(name)
        obj, targets, temporal = _object_and_targets(verb, sent, state, s_index, known,
                                                     exclude=set(members),
                                                     action_ids=action_ids,
                                                     repaired=verb.i in repaired)
        particle = next((c.lemma_.lower() for c in verb.children if c.dep_ == "prt"), None)
        temporal = _temporal_of(verb, action_ids) + temporal
        lemma = _action_lemma(verb)
        for name in members:
            state.characters[name].actions.append(ScriptAction(
                verb=lemma, sentence=s_index, token=verb.i, object=obj, targets=list(targets),
                particle=particle, temporal=list(temporal), order=order[verb.i]))
        if obj is not None and obj not in members:
            state.mention(obj)
            passive = PASSIVE_COUNTERPART.get(lemma) or (
                _participle(lemma) if lemma in CONTACT_VERBS else None)
            if passive:
                state.characters[obj].actions.append(ScriptAction(
                    verb=passive, sentence=s_index, token=verb.i, object=members[0],
                    targets=[t for t in targets if not t.is_character], passive=True,
                    temporal=[("with", lemma)], order=order[verb.i] + 0.01))
        state.last_subjects.append(members[-1])


def _participle(lemma: str) -> str:
    if lemma in {"hit", "put", "cut", "set"}:
        return lemma
    if lemma.endswith("e"):
        return lemma + "d"
    return lemma + "ed"


def _is_verb(token: Any) -> bool:
    if token.pos_ == "VERB":
        return True
    return token.pos_ == "AUX" and token.dep_ == "ROOT" and token.lemma_ not in {"be", "have"}


def _verbish_lemma(text: str) -> str | None:
    lower = text.lower()
    for cut in (2, 1):
        if lower.endswith("es"[-cut:]) and lower[:-cut] in MOTION_VERBS:
            return lower[:-cut]
    return None


def _is_verbish_noun(token: Any, known: set[str]) -> bool:
    """A third-person verb the parser read as a noun: "shoots", "screens" right after a
    character or after "and"."""
    if token.pos_ not in {"NOUN", "PROPN"} or token.tag_ not in {"NNS", "NNP", "NN"}:
        return False
    if _verbish_lemma(token.text) is None or token.text in known or PLAYER_ID.match(token.text):
        return False
    prev = token.nbor(-1) if token.i > token.sent.start else None
    # "the shoots" is a noun; in "The guard shoots" the parser hangs the subject's "The" on
    # the verb, so a determiner counts only when no character stands between it and the word.
    prev_name = _name_of(prev, known) if prev is not None else None
    if any(c.dep_ == "det" and (prev_name is None or c.i > prev.i) for c in token.children):
        return False
    return prev is not None and (prev.lower_ in {"and", "then", ","} or
                                 prev_name is not None or
                                 prev.lower_ in SUBJECT_PRONOUNS | GROUP_PRONOUNS | {"who"})


def _is_light_verb(token: Any) -> bool:
    return _lemma(token) in LIGHT_VERBS and any(
        c.dep_ == "xcomp" and c.pos_ == "VERB" for c in token.children)


def _lemma(token: Any) -> str:
    if token.pos_ != "VERB":
        guess = _verbish_lemma(token.text)
        if guess:
            return guess
    return token.lemma_.lower()


def _action_lemma(token: Any) -> str:
    """The action a verb names; for "sets a screen" / "takes a shot" the noun's action."""
    lemma = _lemma(token)
    if lemma in SUPPORT_VERBS:
        for child in token.children:
            if child.dep_ == "dobj" and child.lemma_.lower() in ACTION_NOUNS:
                return ACTION_NOUNS[child.lemma_.lower()]
    return lemma


def _clause_governor(token: Any, action_ids: set[int]) -> tuple[str | None, Any | None]:
    """For an action inside "after/before/while ..." return that word and the action it
    modifies ("After A3 screens D2, A2 runs": ("after", runs))."""
    node = token
    while node.head is not node:
        head = node.head
        word = head.lemma_.lower()
        if word in {"after", "before", "while", "until", "once", "when", "as"} and \
                head.dep_ in {"prep", "mark", "advmod"}:
            target = head.head
            return word, target if target.i in action_ids else None
        for child in node.children:
            if child.dep_ == "mark" and child.lemma_.lower() in {"after", "before", "while",
                                                                 "when", "as", "until"}:
                return child.lemma_.lower(), head if head.i in action_ids else None
        if node.i in action_ids and node is not token:
            return None, None
        node = head
    return None, None


def _verb_order(verbs: list[Any], action_ids: set[int]) -> dict[int, float]:
    """Text order, except that an ``after`` clause happens before the verb it modifies and
    a ``before`` clause after it ("After A1 passes, A2 shoots")."""
    order = {v.i: float(k) for k, v in enumerate(sorted(verbs, key=lambda v: v.i))}
    for v in verbs:
        word, governed = _clause_governor(v, action_ids)
        if governed is not None:
            if word == "after":
                order[v.i] = order[governed.i] - 0.5
            elif word == "before":
                order[v.i] = order[governed.i] + 0.5
    return order


def _temporal_of(verb: Any, action_ids: set[int]) -> list[tuple[str, str | None]]:
    words: list[tuple[str, str | None]] = []
    word, governed = _clause_governor(verb, action_ids)
    if word:
        words.append((word, _lemma(governed) if governed is not None else None))
    for child in verb.children:
        lemma = child.lemma_.lower()
        if lemma in TEMPORAL_WORDS and child.dep_ == "advmod" and lemma != word:
            words.append((lemma, None))
    prev = verb.nbor(-1) if verb.i > verb.sent.start else None
    if prev is not None and prev.lower_ == "then" and not any(w == "then" for w, _ in words):
        words.append(("then", None))
    return words


# --------------------------------------------------------------------------- who and whom
def _subject_of(verb: Any, state: _State, s_index: int, known: set[str],
                subjects: dict[int, _Mention]) -> _Mention | None:
    for child in verb.children:
        if child.dep_ in {"nsubj", "nsubjpass", "csubj"}:
            if child.lemma_.lower() in {"who", "that", "which"} and verb.dep_ == "relcl":
                return _character_of(verb.head, state, s_index, known, role="subject")
            mention = _character_of(child, state, s_index, known, role="subject")
            if mention is not None:
                return mention
    if verb.dep_ == "relcl":
        return _character_of(verb.head, state, s_index, known, role="subject")
    if verb.i > verb.sent.start and verb.dep_ in {"conj", "ccomp", "dep", "advcl"}:
        # "A3 sets a screen on D2 and A2 cuts": the parser hangs A2 on the wrong word.
        prev = verb.nbor(-1)
        if prev.dep_ in {"conj", "compound", "pobj", "dobj"} and _name_of(prev, known):
            return _Mention(_name_of(prev, known))
    if verb.dep_ in {"conj", "xcomp", "advcl", "pcomp", "ccomp", "dep"}:
        head = verb.head
        while head.head is not head and head.i not in subjects and not _is_verb(head):
            head = head.head
        if head.i in subjects:
            return subjects[head.i]
        if head is not verb and _is_verb(head):
            return _subject_of(head, state, s_index, known, subjects)
    return None


def _subject_of_repaired(verb: Any, sent: Any, subjects: dict[int, _Mention], state: _State,
                         s_index: int, known: set[str]) -> _Mention | None:
    """Subject of a verb tagged as a noun: the character just before it, or after "and" the
    subject of the previous action."""
    prev = verb.nbor(-1)
    if prev.lower_ in {"and", "then", ","}:
        earlier = [i for i in subjects if i < verb.i]
        return subjects[max(earlier)] if earlier else None
    if prev.lower_ == "who":
        head = prev.head if prev.head is not verb else verb.head
        return _character_of(head, state, s_index, known, role="subject")
    return _character_of(prev, state, s_index, known, role="subject")


def _character_of(token: Any, state: _State, s_index: int, known: set[str],
                  role: str, exclude: set[str] = frozenset()) -> _Mention | None:
    """The character a token names, resolving pronouns; None for things and places."""
    word = token.text
    lower = word.lower()
    if lower in GROUP_PRONOUNS:
        conj = _conj_group(token, state, s_index, known)
        # "Alice and Bob walk. They wait.": the last plural subject, else everyone so far
        members = conj or state.last_group or tuple(state.recent)
        if not members:
            state.problems.append(Problem(s_index, word, "'they' has no characters before it"))
            return None
        return _Mention("+".join(members), True, members)
    if lower in SUBJECT_PRONOUNS or lower in OBJECT_PRONOUNS or lower in {"his", "hers"}:
        if role == "subject":
            candidates = [n for n in reversed(state.last_subjects)] + list(reversed(state.recent))
        else:
            candidates = list(reversed(state.recent))
        candidates = [c for c in candidates if c not in exclude]
        if not candidates:
            state.problems.append(Problem(s_index, word,
                                          "pronoun with no character before it; name them"))
            return None
        return _Mention(candidates[0])
    if lower in THING_PRONOUNS:
        return None
    name = _name_of(token, known)
    if name is None:
        return None
    group = _conj_group(token, state, s_index, known)
    if group and len(group) > 1:
        return _Mention("+".join(group), True, group)
    return _Mention(name)


def _conj_group(token: Any, state: _State, s_index: int, known: set[str]) -> tuple[str, ...]:
    """"Alice and Bob walk" -> both; the conjuncts of a subject noun."""
    names = []
    for t in [token, *[c for c in token.conjuncts]]:
        name = _name_of(t, known)
        if name:
            names.append(name)
    return tuple(dict.fromkeys(names)) if len(names) > 1 else ()


def _name_of(token: Any, known: set[str]) -> str | None:
    text = token.text
    if text in known or PLAYER_ID.match(text):
        return text
    if token.pos_ == "PROPN" or (token.ent_type_ in {"PERSON", "ORG", "NORP"} and
                                 token.pos_ != "PRON"):
        parts = [c.text for c in token.lefts if c.dep_ == "compound" and c.pos_ == "PROPN"]
        return " ".join([*parts, text])
    if token.pos_ == "NOUN" and token.lemma_.lower() in PERSON_NOUNS and \
            token.lemma_.lower() not in NOT_CHARACTER_NOUNS:
        return token.lemma_.lower()
    return None


def _object_and_targets(verb: Any, sent: Any, state: _State, s_index: int, known: set[str],
                        exclude: set[str], action_ids: set[int], repaired: bool,
                        ) -> tuple[str | None, list[Target], list[tuple[str, str | None]]]:
    """The object character (an interaction), the prepositional targets, and the temporal
    links found in prepositions that govern another action ("after A3 screens")."""
    obj: str | None = None
    targets: list[Target] = []
    temporal: list[tuple[str, str | None]] = []
    lemma = _action_lemma(verb)
    objects = [c for c in verb.children if c.dep_ in {"dobj", "dative", "obj", "iobj"}]
    if repaired and verb.i + 1 < sent.end:
        objects.append(verb.nbor(1))
    for child in objects:
        mention = _character_of(child, state, s_index, known, role="object", exclude=exclude)
        if mention is not None and not mention.is_group:
            obj = obj or mention.name
    preps = [t for t in sent if t.dep_ in {"prep", "agent"}
             and (t.head.i in action_ids or t.head.i < verb.i < t.i)
             and _nearest_action(t, action_ids) == verb.i]
    preps += [g for c in verb.children if c.dep_ in {"prt", "advmod"} for g in c.children
              if g.dep_ == "prep"]                  # "passes it back to A1", "over to A3"
    if lemma != _lemma(verb):   # "sets a screen on D2": the noun carries the prepositions
        preps += [g for c in objects if c.lemma_.lower() in ACTION_NOUNS for g in c.children
                  if g.dep_ == "prep"]
    for prep in preps:
        inner = [t for t in prep.subtree if t.i in action_ids and t is not verb]
        if inner and prep.lemma_.lower() in CLAUSE_PREPS:
            temporal.append((prep.lemma_.lower(), _lemma(inner[0])))
            continue
        for pobj in [c for c in prep.children if c.dep_ == "pobj"]:
            for node in [pobj, *pobj.conjuncts]:
                if node.i in action_ids or (node.i + 1 in action_ids and node is not pobj):
                    continue
                name = _name_of(node, known)
                mention = _Mention(name) if name else _character_of(
                    node, state, s_index, known, role="object", exclude=exclude)
                if mention is not None and not mention.is_group:
                    if obj is None and (prep.lemma_.lower() == "to" and lemma in TRANSFER_VERBS
                                        or prep.lemma_.lower() in {"on", "for"}
                                        and lemma in {"screen", "block", "pick"}):
                        obj = mention.name
                    else:
                        targets.append(Target(prep.lemma_.lower(), mention.name, True))
                    continue
                if node.pos_ in {"NOUN", "PROPN"}:
                    name = _noun_phrase(node)
                    targets.append(Target(prep.lemma_.lower(), name))
                    state.objects.append(name)
    return obj, targets, temporal


def _nearest_action(token: Any, action_ids: set[int]) -> int:
    """The action a preposition belongs to: the nearest action before it in the text. The
    small parser often hangs "from the wing" on the first of two verbs ("catches ... and
    shoots from the wing")."""
    before = [i for i in action_ids if i < token.i]
    return max(before) if before else token.head.i


def _noun_phrase(token: Any) -> str:
    """"the free throw line" -> "free throw line" (modifiers kept, determiners dropped)."""
    parts = [t.text.lower() for t in token.subtree if t.i < token.i
             and t.dep_ in {"compound", "amod", "nmod"} and t.pos_ in {"NOUN", "ADJ", "PROPN"}]
    return " ".join([*parts, token.lemma_.lower()])
