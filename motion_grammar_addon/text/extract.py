"""Dependency parse -> per-character action chains (thesis 5.2-5.3).

spaCy gives tokens, lemmas, POS and dependencies; this module reads who does what to whom and
where: subjects (``nsubj``, inherited along ``conj``/``xcomp``, ``who`` of a relative clause,
the ``by`` agent of a passive verb), objects (``dobj``/``dative``; the receiver of a
transferred ball; the subject of a passive verb), prepositional targets (``prep`` + ``pobj``)
and temporal words. Parser mistakes are survived and reported: a verb tagged as a noun inside
a verb chain is read as a verb, a name the parser hung on a verb as a modifier ("Tom
dribbles ... while ...": Tom a compound) is its subject, a pronoun with no antecedent or a
sentence without a verb becomes a ``Problem`` and the rest still animates.

A pass gives its receiver a catch; a verb that restates it ("Jerry catches it", "gets the
ball", "receives the pass") is merged into that catch, and one that names the passer
("catches the pass from Tom") implies the pass (``_merge_receptions``).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from typing import Any, Iterable

from ..errors import TextError
from .lexicon import load_lexicon
from .model import ParsedScript, Problem, ScriptAction, ScriptCharacter, Target, script_problem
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
PRONOUN_GENDER = {"he": "m", "him": "m", "his": "m", "she": "f", "her": "f", "hers": "f"}
NOUN_GENDER = {"man": "m", "boy": "m", "king": "m", "waiter": "m", "woman": "f", "girl": "f",
               "queen": "f", "waitress": "f"}
# Directions the small parser tags as verbs ("fakes left": the verb "leave").
DIRECTION_WORDS = frozenset({"left", "right"})
OBJECT_PRONOUNS = {"him", "her", "me", "us"}
GROUP_PRONOUNS = {"they", "them"}
THING_PRONOUNS = {"it", "this", "that"}
# A lexicon phrase that describes no motion ("runs a pick and roll", "picks up the ball").
NO_ACTION = "none"
# Terminals that need the ball: a bare verb with one of them belongs to whoever has it.
HOLDER_TERMINALS = frozenset({"shoot", "layup", "dribble", "pivot_left", "pivot_right",
                              "fake_shot", "pass"})
# Prepositions of a place where a receiver catches ("to A2 at the elbow", "on the wing").
RECEIVER_PREPS = frozenset({"at", "on", "in", "near", "inside", "under"})
# Verbs that end a shot already told: "pulls up for a jumper ... but A1 scores".
RESULT_VERBS = frozenset({"score", "make", "sink", "convert", "finish"})
# Verbs that only carry another verb ("tries to shoot", "starts running").
LIGHT_VERBS = frozenset({"try", "start", "begin", "decide", "want", "continue", "keep",
                         "attempt", "manage", "seem", "need", "plan", "go", "jump", "rise",
                         "look"})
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
fall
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
# Verbs that can say the ball is received ("catches it", "gets the ball", "receives the pass").
RECEIVE_VERBS = frozenset({"catch", "receive", "get", "take", "grab", "collect", "gather",
                           "secure", "snag", "accept", "haul", "corral", "pull", "pick",
                           "rebound"})
# ... and those that say it with no object ("catches and shoots").
RECEIVE_ALONE = frozenset({"catch", "receive", "rebound"})
# Objects that are the ball or the pass itself.
BALL_NOUNS = frozenset({"ball", "pass", "lob", "feed", "rock", "outlet", "handoff", "hand-off",
                        "dish", "kickout", "entry", "inbound", "inbounds", "toss", "throw",
                        "bounce", "alley-oop", "oop", "rebound"})
# Verbs that end the ball's trip (nobody catches a shot).
SHOT_VERBS = frozenset({"shoot", "score", "dunk", "lay", "layup", "finish", "hook", "tip"})
# Dependencies under which the small parser hangs a subject on its verb by mistake
# ("Tom dribbles toward the basket while ...": "Tom" a compound of "dribbles").
STRAY_SUBJECT_DEPS = frozenset({"compound", "npadvmod", "nmod", "dep", "amod", "appos",
                                "poss", "nummod"})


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
    handed: set[str] = field(default_factory=set)         # things handed over so far
    gender: dict[str, str] = field(default_factory=dict)  # "m"/"f" once a noun or pronoun says
    said: dict[tuple[int, str], str] = field(default_factory=dict)  # (sentence, gender) -> name
    holder: str | None = None                             # who has the ball now
    holder_since: int = -1                                # the sentence they got it in
    shooter: str | None = None                            # who shot last
    sentence: int = 0                                     # the sentence being read
    passer_of: dict[str, str] = field(default_factory=dict)  # receiver -> who passed to them
    verb_terminal: str | None = None                      # the verb being read, by the lexicon

    def mention(self, name: str) -> None:
        self.characters.setdefault(name, ScriptCharacter(name))
        if name in NOUN_GENDER:
            self.gender.setdefault(name, NOUN_GENDER[name])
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
    _merge_receptions(state)
    _drop_results(state)
    characters = [state.characters[n] for n in state.characters]
    for character in characters:
        character.actions.sort(key=lambda a: (a.sentence, a.order))
    return ParsedScript(sentences=sentences, characters=characters,
                        problems=state.problems, objects=list(dict.fromkeys(state.objects)))


# --------------------------------------------------------------------------- sentences
def _read_sentence(sent: Any, s_index: int, state: _State, known: set[str]) -> None:
    """Every action verb of one sentence, in word order, with its subject, object and
    places (a sentence without one is a problem)."""
    verbs, repaired = _sentence_verbs(sent, s_index, state, known)
    if not verbs:
        state.problems.append(_no_verb_problem(sent, s_index))
        return
    action_ids = {v.i for v in verbs}
    order = _verb_order(verbs, action_ids)
    subjects: dict[int, _Mention] = {}
    state.sentence = s_index
    for verb in sorted(verbs, key=lambda v: v.i):
        _read_verb(verb, sent, s_index, state, known, _VerbContext(
            repaired=verb.i in repaired, action_ids=action_ids, order=order[verb.i],
            subjects=subjects))


def _sentence_verbs(sent: Any, s_index: int, state: _State,
                    known: set[str]) -> tuple[list[Any], set[int]]:
    """The sentence's action verbs, and those the rules retagged from a noun (each said as
    a warning). A player id is never a verb, though the small model may tag one so ("D3
    guards A3"); light verbs, directions ("fakes left") and a play's name are none."""
    repaired = {t.i for t in sent if t._.mg_retagged and not (
        PLAYER_ID.match(t.text) or t.text in known)}
    verbs = [t for t in sent if t.i in repaired or (_is_verb(t) and not (
        PLAYER_ID.match(t.text) or t.text in known))]
    verbs = [v for v in verbs if not _is_light_verb(v) and not _is_direction(v, repaired)
             and not _inside_no_action(v)]
    for t in sent:
        if t.i in repaired:
            state.problems.append(script_problem(
                s_index, t.text, "tagged as a noun by the parser; read as a verb"))
    return verbs, repaired


def _no_verb_problem(sent: Any, s_index: int) -> Problem:
    root = sent.root
    word = root.text if root.pos_ in {"NOUN", "PROPN"} and root.tag_ in {"NNS", "NNP"} \
        else ""
    read_as = f" (the parser read '{word}' as a noun; reword it, e.g. a simpler verb)" \
        if word else ""
    return script_problem(s_index, word, f"no verb found in '{sent.text.strip()}'{read_as};"
                          " nothing is animated for it", severity="error")


@dataclass
class _VerbContext:
    """What reading one verb needs to know of its sentence."""

    repaired: bool                     # retagged from a noun by the rules
    action_ids: set[int]               # the sentence's action verbs
    order: float                       # its place in time within the sentence
    subjects: dict[int, _Mention]      # subjects of the verbs read so far


def _read_verb(verb: Any, sent: Any, s_index: int, state: _State, known: set[str],
               ctx: _VerbContext) -> None:
    """One verb: its subject (carried over, resolved by the ball holder), object and
    places, as actions of every member of the subject and the object's passive side."""
    state.verb_terminal = _terminal_of(verb)
    if ctx.repaired:
        subject = _subject_of_repaired(verb, sent, ctx.subjects, state, s_index, known)
    else:
        subject = _subject_of(verb, state, s_index, known, ctx.subjects)
    if subject is None and _thing_subject(verb, known) is not None:
        # "before the help arrives", "the ball goes in": no character's motion
        state.problems.append(script_problem(
            s_index, verb.text, f"'{_thing_subject(verb, known).text} {verb.text}' names "
            "no character; nothing is animated for it"))
        return
    if subject is None:
        state.problems.append(script_problem(
            s_index, verb.text, "no character does this; name who does it",
            severity="error"))
        return
    subject = _ball_holder_subject(verb, subject, state, s_index, known)
    ctx.subjects[verb.i] = _shared_subject(verb, subject, state, s_index, known)
    if verb._.mg_action == NO_ACTION:
        return         # "picks up the ball, pivots ...": no motion, but the subject
    members = subject.members if subject.is_group else (subject.name,)
    if subject.is_group:
        state.last_group = tuple(members)
    for name in members:
        state.mention(name)
    roles = _object_and_targets(verb, sent, state, s_index, known, exclude=set(members),
                                action_ids=ctx.action_ids, repaired=ctx.repaired)
    receiver_targets = _resolve_roles(verb, roles, state, members)
    lemma = _action_lemma(verb)
    obj, targets = roles.obj, roles.targets
    receives = _is_reception(verb, obj, targets, state, ctx.repaired)
    particle = next((c.lemma_.lower() for c in verb.children if c.dep_ == "prt"), None)
    temporal = _temporal_of(verb, ctx.action_ids) + roles.temporal
    for name in members:
        state.characters[name].actions.append(ScriptAction(
            verb=lemma, sentence=s_index, token=verb.i, object=obj, targets=list(targets),
            particle=particle, temporal=list(temporal), order=ctx.order,
            word=verb.text, receives=receives and not subject.is_group,
            lexeme=verb._.mg_action))
    if roles.thing and _hands_over(lemma, state):
        state.handed.add(roles.thing)
    _track_ball(state, members, obj, state.verb_terminal, receives)
    if obj is not None and obj not in members:
        state.mention(obj)
        passive = _passive_side(lemma, roles.receives_thing, state.verb_terminal,
                                verb._.mg_action is not None)
        if passive:
            state.characters[obj].actions.append(ScriptAction(
                verb=passive, sentence=s_index, token=verb.i, object=members[0],
                targets=receiver_targets, passive=True,
                temporal=[("with", lemma)], order=ctx.order + 0.01, word=verb.text))
    _implied_by_phrase(verb, s_index, state, members, obj, ctx.order)
    state.last_subjects.append(members[-1])


SCREEN_NOUNS = frozenset({"screen", "pick"})
SHOT_NOUNS = {"layup": "layup", "lay-up": "layup", "dunk": "dunk", "shot": "shoot",
              "jumper": "shoot", "three": "shoot"}


def _implied_by_phrase(verb: Any, s_index: int, state: _State, members: tuple[str, ...],
                       obj: str | None, order: float) -> None:
    """Actions another character's words imply: "runs off a screen from the center" (the
    center screens for the runner), "dishes it to the center for the layup" (the center
    lays it up after the catch)."""
    action = state.characters[members[0]].actions[-1] if members else None
    if action is None or action.token != verb.i:
        return
    off = any(t.prep == "off" and t.name in SCREEN_NOUNS for t in action.targets)
    screener = next((t for t in action.targets if t.prep == "from" and t.is_character), None)
    if off and screener is not None and screener.name not in members:
        for name in members:
            state.characters[name].actions[-1].targets = [
                t for t in state.characters[name].actions[-1].targets if t is not screener]
        state.mention(screener.name)
        state.characters[screener.name].actions.append(ScriptAction(
            verb="screen", sentence=s_index, token=verb.i, targets=[
                Target("for", members[0], True)] + [t for t in action.targets
                                                     if t.prep in {"at", "on", "near"}],
            order=order - 0.02, word=verb.text, implied=True))
    # "for the layup" hangs on the verb or on the receiver
    shot = next((SHOT_NOUNS[p.lower_] for prep in verb.subtree if prep.lower_ == "for"
                 and prep.dep_ == "prep" for p in prep.children
                 if p.dep_ == "pobj" and p.lower_ in SHOT_NOUNS), None)
    if shot is not None and obj is not None and obj not in members and \
            state.verb_terminal == "pass":
        state.characters[obj].actions.append(ScriptAction(
            verb=shot, sentence=s_index, token=verb.i, order=order + 0.02, word=verb.text,
            implied=True))
        state.holder, state.shooter = None, obj


def _resolve_roles(verb: Any, roles: "_Roles", state: _State,
                   members: tuple[str, ...]) -> list[Target]:
    """The object and places the words leave implicit, by what the verb does (``roles`` is
    updated); returns the places where the object receives a handed ball."""
    if roles.obj is None and state.verb_terminal == "pass" and any(
            c.lower_ == "back" for c in verb.children):
        # "hands it back", "gives it right back": to whoever passed to the subject
        roles.obj = state.passer_of.get(members[0])
        roles.receives_thing = roles.obj is not None
    receiver_targets = [t for t in roles.targets if not t.is_character]
    if roles.obj is not None and roles.obj_token >= 0 and state.verb_terminal == "pass":
        # "passes at the top of the key to Jordan on the left wing": the place after
        # the receiver is where the receiver catches, the one before where the pass is
        receiver_targets = [t for t in receiver_targets if t.token > roles.obj_token
                            and t.prep in RECEIVER_PREPS]
        roles.targets = [t for t in roles.targets if t not in receiver_targets]
        there = next((c for c in verb.children if c.lower_ == "there"), None)
        if there is not None and not receiver_targets:
            # "hits her there", "dumps it off to him there": where the receiver went
            receiver_targets = _last_place(state, roles.obj, there.i)
    if roles.obj is None and state.verb_terminal == "guard":
        # "stays on him", "switches onto A1", "traps him at half court": the one guarded
        marked = next((t for t in roles.targets if t.is_character and t.prep in {
            "on", "onto", "with", "behind"}), None)
        if marked is not None:
            roles.obj = marked.name
            roles.targets = [t for t in roles.targets if t is not marked]
    on_ball = state.holder or state.shooter
    if state.verb_terminal in {"run", "block"} and not any(
            t.is_character for t in roles.targets) and on_ball not in (None, *members) \
            and (verb._.mg_action in {"close out", "step up"} or _lemma(verb) in HELP_VERBS):
        # "D2 closes out", "D5 rotates over": on the one with the ball (or who just shot)
        roles.targets = [*roles.targets, Target("on", on_ball, True)]
    if state.verb_terminal == "push" and roles.obj is None and any(
            p.lower_ in {"into", "through"} and any(
                o.dep_ == "pobj" and o.lemma_.lower() in SCREEN_NOUNS | {"it"}
                for o in p.children) for p in verb.children):
        # "runs into the pick", "fights through the screen": against the screener, and
        # the screen is set on this defender when the script named none
        _against_screener(state, roles, members)
    if state.verb_terminal == "block" and roles.thing in {None, "shot"} and roles.obj is None \
            and (state.holder or state.shooter) not in (None, *members):
        # "jumps to block it / the shot": the shooter's
        roles.targets = [*roles.targets, Target("on", state.holder or state.shooter, True)]
    return receiver_targets


def _against_screener(state: _State, roles: "_Roles", members: tuple[str, ...]) -> None:
    """The last screen set before the verb being read is the one pushed against."""
    screens = [(a.sentence, a.order, name, a) for name, c in state.characters.items()
               for a in c.actions if not a.passive and name not in members
               and (a.verb in SCREEN_NOUNS | {"screen"} or a.lexeme == "screen")]
    if not screens:
        return
    _s, _o, screener, screen = max(screens, key=lambda r: (r[0], r[1]))
    roles.obj = screener
    roles.targets = [t for t in roles.targets if t.name not in SCREEN_NOUNS | {"it"}]
    if screen.object is None and len(members) == 1:
        screen.object = members[0]


def _last_place(state: _State, who: str, token: int) -> list[Target]:
    """The court place the script last put ``who`` at, as the place of ``token``."""
    character = state.characters.get(who)
    for action in reversed(character.actions if character else []):
        place = next((t for t in reversed(action.targets) if not t.is_character
                      and t.prep not in {"from", "off", "toward", "towards", "past"}), None)
        if place is not None:
            return [Target("at", place.name, token=token)]
    return []


# A defender's run at whoever has the ball when it names nobody ("D5 rotates over").
HELP_VERBS = frozenset({"collapse", "help", "rotate", "recover", "scramble"})
MOVE_TERMINALS = frozenset({"run", "walk", "dribble"})
BALL_TERMINALS = frozenset({"shoot", "layup", "pass", "dribble", "fake_shot", "pivot_left",
                            "pivot_right", "hold"})


def _terminal_of(verb: Any) -> str | None:
    """The terminal the lexicon gives a verb (its phrase, "verb particle", or lemma)."""
    lexicon = load_lexicon()
    particle = next((c.lemma_.lower() for c in verb.children if c.dep_ == "prt"), None)
    lemma = _action_lemma(verb)
    for phrase in (verb._.mg_action, f"{lemma} {particle}" if particle else None, lemma):
        if phrase and lexicon.terminal(phrase):
            return lexicon.terminal(phrase)
    return None


def _own_subject(verb: Any, known: set[str]) -> bool:
    """Whether a verb names its doer (a subject, an agent, or a name right before it)."""
    if any(c.dep_ in {"nsubj", "nsubjpass", "csubj"} for c in verb.children) or \
            _passive_agent(verb) is not None or verb.dep_ == "relcl":
        return True
    prev = verb.nbor(-1) if verb.i > verb.sent.start else None
    return prev is not None and (_name_of(prev, known) is not None or prev.pos_ == "PRON")


def _ball_holder_subject(verb: Any, subject: _Mention, state: _State, s_index: int,
                         known: set[str]) -> _Mention:
    """A bare ball verb ("..., spins and lays it up") carried over from a player who has
    just passed the ball belongs to the player who has it (given the ball in this very
    sentence): the one-holder rule decides, and the reading is reported."""
    holder = state.holder
    if subject.is_group or holder is None or holder == subject.name or \
            state.verb_terminal not in HOLDER_TERMINALS or _own_subject(verb, known) or \
            state.holder_since != s_index or state.passer_of.get(holder) != subject.name:
        return subject
    state.problems.append(script_problem(
        s_index, verb.text, f"'{verb.text}' has no subject of its own; read as {holder}, "
        f"who has the ball (not {subject.name}, who passed it)",
        hint="name the player if that is wrong"))
    return _Mention(holder)


def _track_ball(state: _State, members: tuple[str, ...], obj: str | None,
                terminal: str | None, receives: bool) -> None:
    """Who has the ball after this verb: the receiver of a pass, whoever dribbles, holds or
    receives it; nobody after a shot. It decides pronouns ("X passes to Y and she
    shoots": she has the ball, so she is Y)."""
    if len(members) != 1:
        return
    who = members[0]
    if terminal == "pass" and obj is not None:
        state.holder, state.holder_since = obj, state.sentence
        state.passer_of[obj] = who
    elif receives or terminal in {"dribble", "hold", "pivot_left", "pivot_right",
                                  "fake_shot"}:
        if state.holder != who:
            state.holder, state.holder_since = who, state.sentence
    elif terminal in {"shoot", "layup"}:
        state.holder, state.shooter = None, who


def _hands_over(lemma: str, state: _State) -> bool:
    """Whether the verb being read hands a thing to its "to" character: a transfer verb,
    or any verb the lexicon acts as a pass ("reverses it to Kira", "dumps it off to A5")."""
    return lemma in TRANSFER_VERBS or state.verb_terminal == "pass"


def _passive_side(lemma: str, receives_thing: bool, terminal: str | None = None,
                  phrase: bool = False) -> str | None:
    """The object's side of an interaction: the receiver of a handed thing catches it ("kicks
    the ball to Alice": Alice catches, she is not kicked), and so does the player a pass
    verb of the lexicon names ("finds the center", "feeds Jamal", "hits her there"); a
    screen is pushed against; the direct object of a contact verb undergoes it ("punches
    Bob": Bob is punched)."""
    if receives_thing and lemma in TRANSFER_VERBS or terminal == "pass" and (
            receives_thing or lemma not in CONTACT_VERBS or phrase):
        return "catch"         # not "kicks Alice" (a contact verb), but "hits her there"
    if lemma in PASSIVE_COUNTERPART:
        return PASSIVE_COUNTERPART[lemma]
    return _participle(lemma) if lemma in CONTACT_VERBS else None


def _is_reception(verb: Any, obj: str | None, targets: list[Target], state: _State,
                  repaired: bool) -> bool:
    """Whether a verb says its subject receives the ball: "catches it", "receives the pass",
    "gets the ball (from Tom)", "catches and shoots". Not "gets open", "takes a shot" or
    "takes the ball to the rim" (a move), nor a verb with a character as its object."""
    lemma = _lemma(verb)
    if lemma not in RECEIVE_VERBS or obj is not None or _action_lemma(verb) != lemma:
        return False
    things = [c for c in verb.children if c.dep_ in {"dobj", "obj"}]
    if repaired and not things and verb.i + 1 < verb.sent.end:
        things = [verb.nbor(1)] if verb.nbor(1).pos_ in {"PRON", "NOUN"} else []
    if not things:
        return lemma in RECEIVE_ALONE and not any(t.prep in {"to", "toward", "towards", "into"}
                                                  for t in targets)
    if lemma not in RECEIVE_ALONE and any(t.prep in {"to", "toward", "towards", "into"}
                                          and not t.is_character for t in targets):
        return False
    return any(t.lower_ in THING_PRONOUNS or t.lemma_.lower() in BALL_NOUNS | state.handed
               for t in things)


def _participle(lemma: str) -> str:
    if lemma in {"hit", "put", "cut", "set"}:
        return lemma
    if lemma.endswith("e"):
        return lemma + "d"
    return lemma + "ed"


def _is_direction(token: Any, repaired: set[int]) -> bool:
    """"fakes left", "cuts right": a direction right after a verb, which the small parser
    may tag as the verb "leave"."""
    if token.lower_ not in DIRECTION_WORDS or token.i == token.sent.start:
        return False
    prev = token.nbor(-1)
    return prev.i in repaired or prev.pos_ == "VERB"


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


def _inside_no_action(token: Any) -> bool:
    """A word inside the object of a phrase that is no motion ("run a pick and roll": the
    "roll" is the play's name)."""
    return any(a._.mg_action == NO_ACTION and any(
        token.i in {t.i for t in c.subtree} for c in a.children if c.dep_ == "dobj")
        for a in token.ancestors)


def _is_light_verb(token: Any) -> bool:
    """"tries to shoot", "goes up to block it" (the parser's xcomp or purpose advcl)."""
    return _lemma(token) in LIGHT_VERBS and any(
        c.pos_ == "VERB" and (c.dep_ == "xcomp" or c.dep_ == "advcl" and any(
            a.dep_ == "aux" and a.lower_ == "to" for a in c.children))
        for c in token.children)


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
    while node.head.i != node.i:       # spaCy makes a new Token per access: compare .i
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
        if node.i in action_ids and node.i != token.i:
            return None, None
        node = head
    return None, None


def _verb_order(verbs: list[Any], action_ids: set[int]) -> dict[int, float]:
    """Text order, except that an ``after`` clause happens before the verb it modifies and
    a ``before`` clause after it ("After A1 passes, A2 shoots")."""
    order = {v.i: float(k) for k, v in enumerate(sorted(verbs, key=lambda v: v.i))}
    for v in verbs:
        if v.tag_ == "VBG" and (v.dep_ == "relcl" or v.dep_ in {"advcl", "acl", "ccomp"}
                                and v.i > 0 and v.nbor(-1).pos_ in {"PROPN", "NOUN"}):
            # "dumps it off to A5 rolling to the basket": A5's roll is under way
            # "bounces it to Nia, who is cutting along the baseline": under way before
            governor = next((a for a in v.ancestors if a.i in action_ids), None)
            if governor is not None:
                order[v.i] = order[governor.i] - 0.5
                continue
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


# --------------------------------------------------------------------------- receptions
def _merge_receptions(state: _State) -> None:
    """One catch per pass. A pass already gives its receiver a catch, so a later "Jerry
    catches it" (or "gets the ball", "receives it") is that catch, not a second one: it is
    merged into it (its place words added). When no pass to the receiver is pending, the
    verb names the passer ("catches the pass from Tom": Tom passes, implied), or completes
    a pass that named no receiver ("A1 passes. A2 catches it."); otherwise it stays a catch
    of its own (the receiver starts with the ball)."""
    receptions = sorted(((a.sentence, a.order, name, a) for name, c in state.characters.items()
                         for a in c.actions if a.receives and not a.passive),
                        key=lambda r: (r[0], r[1]))
    for _s, _o, receiver, action in receptions:
        passer = next((t.name for t in action.targets if t.is_character
                       and t.prep in {"from", "off"} and t.name != receiver), None)
        chain = state.characters[receiver].actions
        pending = _pending_catch(chain, action, passer)
        if pending is not None:
            pending.said = action.word
            pending.targets += [t for t in action.targets if t.name != pending.object
                                and t not in pending.targets]
            chain.remove(action)
            continue
        if passer is None:
            open_pass = _open_pass(state, receiver, action)
            if open_pass is None:
                continue
            passer, pass_action = open_pass
            pass_action.object = receiver
        else:
            state.characters.setdefault(passer, ScriptCharacter(passer)).actions.append(
                ScriptAction(verb="pass", sentence=action.sentence, token=action.token,
                             object=receiver, order=action.order - 0.01, word=action.word,
                             implied=True))
        action.verb, action.object, action.passive = "catch", passer, True
        action.said, action.particle = action.word, None
        action.targets = [t for t in action.targets if t.name != passer]
        action.temporal.append(("with", "pass"))


def _drop_results(state: _State) -> None:
    """"pulls up for a jumper ..., but A1 scores": a verb saying a told shot went in is
    no second shot."""
    lexicon = load_lexicon()
    for character in state.characters.values():
        active = [a for a in character.actions if not a.passive]
        for before, action in zip(active, active[1:]):
            shot_before = lexicon.terminal(before.phrase) in {"shoot", "layup"}
            if shot_before and (action.verb in RESULT_VERBS and not action.targets or
                                lexicon.terminal(action.phrase) == "shoot"
                                and action.sentence == before.sentence):
                # "pulls up and takes a shot": one shot, said twice
                before.targets += [t for t in action.targets if t not in before.targets]
                character.actions.remove(action)


def _releases_ball(action: ScriptAction) -> bool:
    """An active ball action that separates two receptions of one character: a pass or a
    shot (the ball has gone), or a catch of its own (a second possession)."""
    return not action.passive and (action.verb in TRANSFER_VERBS | SHOT_VERBS
                                   or action.receives or _terminal_said(action) in {
                                       "pass", "shoot", "layup"})


def _terminal_said(action: ScriptAction) -> str | None:
    """The terminal the lexicon gives an action's words ("inbounds", "reverses it")."""
    return load_lexicon().terminal(action.phrase)


def _pending_catch(chain: list[ScriptAction], reception: ScriptAction,
                   passer: str | None) -> ScriptAction | None:
    """The catch a pass gave this character that ``reception`` restates: the nearest one
    before it with no pass or shot of the character in between, or one later in the same
    sentence ("catches it after Tom passes it to him")."""
    k = chain.index(reception)
    matches = [a for a in chain if a.passive and a.verb == "catch" and a.said is None
               and (passer is None or a.object == passer)]
    for action in reversed(chain[:k]):
        if action in matches:
            return action
        if _releases_ball(action):
            break
    for action in chain[k + 1:]:
        if action.sentence != reception.sentence or _releases_ball(action):
            break
        if action in matches:
            return action
    return None


def _open_pass(state: _State, receiver: str, reception: ScriptAction,
               ) -> tuple[str, ScriptAction] | None:
    """The pass that named no receiver and is the last ball action before ``reception``
    ("A1 passes. A2 catches it."), with its passer."""
    before = sorted(((a.sentence, a.order, name, a) for name, c in state.characters.items()
                     for a in c.actions if (a.sentence, a.order) < (reception.sentence,
                                                                     reception.order)
                     and (_releases_ball(a) or a.passive and a.verb == "catch")),
                    key=lambda r: (r[0], r[1]))
    if not before:
        return None
    _s, _o, name, last = before[-1]
    if name != receiver and (last.verb in TRANSFER_VERBS or _terminal_said(last) == "pass") \
            and last.object is None and not last.passive:
        return name, last
    return None


# --------------------------------------------------------------------------- who and whom
def _shared_subject(verb: Any, subject: _Mention, state: _State, s_index: int,
                    known: set[str]) -> _Mention:
    """The subject a verb passes on to the verbs conjoined with it: its doer, except for a
    passive verb, whose grammatical subject goes on ("Bob is pushed by Alice and falls":
    Bob falls)."""
    if _passive_agent(verb) is None:
        return subject
    patient = next((c for c in verb.children if c.dep_ == "nsubjpass"), None)
    mention = _character_of(patient, state, s_index, known, role="subject") \
        if patient is not None else None
    return mention if mention is not None and not mention.is_group else subject


def _passive_agent(verb: Any) -> Any | None:
    """The doer of a passive verb: "A3 is screened by A4" -> A4 (the ``agent`` "by"); also
    a participle ("Marcus dribbles ..., guarded by D1")."""
    if not any(c.dep_ in {"nsubjpass", "auxpass"} for c in verb.children) and not (
            verb.tag_ == "VBN" and verb.dep_ in {"acl", "advcl", "relcl"}):
        return None
    agent = next((c for c in verb.children if c.dep_ == "agent"), None)
    return next((c for c in agent.children if c.dep_ == "pobj"), None) if agent else None


def _subject_of(verb: Any, state: _State, s_index: int, known: set[str],
                subjects: dict[int, _Mention]) -> _Mention | None:
    agent = _passive_agent(verb)
    if agent is not None:
        mention = _character_of(agent, state, s_index, known, role="subject")
        if mention is not None:
            return mention
    for child in verb.children:
        if child.dep_ in {"nsubj", "nsubjpass", "csubj"}:
            if child.lemma_.lower() in {"who", "that", "which"} and verb.dep_ == "relcl":
                return _relative_head(verb, state, s_index, known)
            if child.lemma_.lower() in BALL_NOUNS and verb._.mg_action == "hold":
                # "The ball starts with A1": the one it is with holds it
                holder = next((g for c in verb.children if c.lower_ == "with"
                               for g in c.children if g.dep_ == "pobj"), None)
                return _character_of(holder, state, s_index, known, role="subject") \
                    if holder is not None else None
            mention = _character_of(child, state, s_index, known, role="subject")
            if mention is None and not (_is_verb(child) or child._.mg_retagged):
                # "and A2 pump fakes": the parser makes the misread "pump" the subject
                # and A2 its compound; the name is the subject
                mention = next((_Mention(_name_of(c, known)) for c in child.lefts
                                if c.dep_ == "compound" and _name_of(c, known)), None)
            if mention is not None:
                return mention
    for child in verb.children:
        if child.dep_ == "nsubj" and child.i in subjects and (
                _is_verb(child) or child._.mg_retagged) and not any(
                c.dep_ == "conj" and _name_of(c, known) for c in child.children):
            # "Sara dribbles hard to her right, draws two defenders and kicks it out":
            # the parser makes the first verb the subject of the second
            return subjects[child.i]
    if _thing_subject(verb, known) is not None:
        return None              # "before the help arrives": not the last subject's
    if verb.dep_ == "relcl":
        return _relative_head(verb, state, s_index, known)
    stray = _stray_subject(verb, known)
    if stray is not None:
        return stray
    if verb.i > verb.sent.start and verb.dep_ in {"conj", "ccomp", "dep", "advcl"}:
        # "A3 sets a screen on D2 and A2 cuts": the parser hangs A2 on the wrong word.
        prev = verb.nbor(-1)
        if prev.dep_ in {"conj", "compound", "pobj", "dobj"} and _name_of(prev, known):
            return _Mention(_name_of(prev, known))
    if verb.dep_ in {"conj", "xcomp", "advcl", "pcomp", "ccomp", "dep"}:
        return _inherited_subject(verb, state, s_index, known, subjects)
    return None


def _thing_subject(verb: Any, known: set[str]) -> Any | None:
    """The verb's own subject when it is a thing, not a character ("the help arrives")."""
    return next((c for c in verb.children if c.dep_ in {"nsubj", "nsubjpass"}
                 and c.pos_ == "NOUN" and not c._.mg_retagged and _name_of(c, known) is None
                 and not any(g.dep_ == "compound" and _name_of(g, known) for g in c.lefts)),
                None)


def _relative_head(verb: Any, state: _State, s_index: int, known: set[str]) -> _Mention | None:
    """The character a relative clause is about: the noun it hangs on, or, when the parser
    hangs it on a place ("kicks it to Maya in the right corner, who shoots"), the nearest
    character named before it in the sentence."""
    mention = _character_of(verb.head, state, s_index, known, role="subject")
    if mention is not None:
        return mention
    for token in reversed(verb.sent[:verb.head.i - verb.sent.start + 1]):
        name = _name_of(token, known)
        if name is not None:
            return _Mention(name)
    return None


def _inherited_subject(verb: Any, state: _State, s_index: int, known: set[str],
                       subjects: dict[int, _Mention]) -> _Mention | None:
    """A conjoined or subordinate verb shares the subject of the verb above it; climbing on
    past verbs with none ("A3 fakes left and drives": "drives" hangs on "left", which hangs
    on the verb "fakes" the parser tagged as a noun)."""
    head = verb.head
    while head.i != verb.i:
        if head.i in subjects:
            return subjects[head.i]
        if _is_verb(head):
            found = _subject_of(head, state, s_index, known, subjects)
            if found is not None:
                return found
        if head.head.i == head.i:
            break
        head = head.head
    return None


def _stray_subject(verb: Any, known: set[str]) -> _Mention | None:
    """The subject of a verb the parser gave none, when a name stands right before it: the
    small model reads "Tom dribbles toward the basket while ..." as the compound noun "Tom
    dribbles" (Tom a ``compound`` of the verb) and "Tom runs to the corner and Jerry dribbles
    ..." with Jerry a conjunct of "corner". A name that is another verb's subject is left
    alone; so are pronouns (they have their own resolution)."""
    for child in verb.lefts:
        if child.dep_ in STRAY_SUBJECT_DEPS and _name_of(child, known) and \
                not _owns_next_role(child):
            return _Mention(_name_of(child, known))
    if verb.i == verb.sent.start:
        return None
    prev = verb.nbor(-1)
    name = _name_of(prev, known)
    if name is None or prev.dep_ in {"nsubj", "nsubjpass"}:
        return None
    return _Mention(name)


def _subject_of_repaired(verb: Any, sent: Any, subjects: dict[int, _Mention], state: _State,
                         s_index: int, known: set[str]) -> _Mention | None:
    """Subject of a verb tagged as a noun: the character just before it ("D1 and D2 trap
    him": both), or after "and" the subject of the previous action."""
    prev = verb.nbor(-1)
    names = _names_before(verb, known)
    if len(names) > 1:
        return _Mention("+".join(names), True, tuple(names))
    if prev.lower_ in {"and", "then", ","}:
        earlier = [i for i in subjects if i < verb.i]
        return subjects[max(earlier)] if earlier else None
    if prev.lower_ == "who":
        head = prev.head if prev.head.i != verb.i else verb.head
        return _character_of(head, state, s_index, known, role="subject")
    return _character_of(prev, state, s_index, known, role="subject")


def _names_before(verb: Any, known: set[str]) -> list[str]:
    """"D1 and D2 trap": the names joined by "and" or commas right before a word."""
    names: list[str] = []
    k = verb.i - 1
    while k >= verb.sent.start:
        name = _name_of(verb.doc[k], known)
        if name is None:
            break
        names.insert(0, name)
        if k - 1 >= verb.sent.start and verb.doc[k - 1].lower_ in {"and", ","}:
            k -= 2
        else:
            break
    return list(dict.fromkeys(names))


def _character_of(token: Any, state: _State, s_index: int, known: set[str],
                  role: str, exclude: set[str] = frozenset()) -> _Mention | None:
    """The character a token names, resolving pronouns; None for things and places."""
    word = token.text
    lower = word.lower()
    if lower == "one" and any(c.lower_ == "other" for c in token.children):
        # "D1 stays on him and the other one runs back": the group's other member
        said = state.last_subjects[-1] if state.last_subjects else None
        others = [m for m in state.last_group if m != said]
        if others:
            return _Mention(others[0])
    if lower in GROUP_PRONOUNS:
        conj = _conj_group(token, state, s_index, known)
        # "Alice and Bob walk. They wait.": the last plural subject, else everyone so far
        members = conj or state.last_group or tuple(state.recent)
        if not members:
            state.problems.append(script_problem(s_index, word,
                                                 "'they' has no characters before it"))
            return None
        return _Mention("+".join(members), True, members)
    if lower in SUBJECT_PRONOUNS or lower in OBJECT_PRONOUNS or lower in {"his", "hers"}:
        if role == "subject":
            candidates = [n for n in reversed(state.last_subjects)] + list(reversed(state.recent))
        else:
            candidates = list(reversed(state.recent))
        gender = PRONOUN_GENDER.get(lower)
        if gender and (s_index, gender) in state.said:
            # "A1 passes to her and she shoots": she is whoever her was
            candidates.insert(0, state.said[(s_index, gender)])
        candidates = [c for c in candidates if c not in exclude
                      and (gender is None or state.gender.get(c, gender) == gender)]
        if not candidates:
            state.problems.append(script_problem(
                s_index, word, "pronoun with no character before it; name them"))
            return None
        candidates = list(dict.fromkeys(candidates))
        if (role == "subject" and state.verb_terminal in BALL_TERMINALS - {"hold"}
                or role == "object" and state.verb_terminal == "guard") \
                and state.holder in candidates:
            # the one-holder rule decides: who shoots, passes or dribbles has the ball
            candidates.remove(state.holder)
            candidates.insert(0, state.holder)
        elif role == "subject" and len(candidates) > 1 and gender and not any(
                c in state.gender for c in candidates[:2]):
            state.problems.append(script_problem(
                s_index, word, f"'{word}' could be {candidates[0]} or {candidates[1]}; read "
                f"as {candidates[0]}", hint="name the player instead of the pronoun"))
        if gender:
            state.gender.setdefault(candidates[0], gender)
            state.said[(s_index, gender)] = candidates[0]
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
        if t.i != token.i and _stray_subject_of_next(t):
            continue        # "by A5 and A1 cuts": A1 is the subject of "cuts", not a doer here
        name = _name_of(t, known)
        if name:
            names.append(name)
    return tuple(dict.fromkeys(names)) if len(names) > 1 else ()


def _stray_subject_of_next(token: Any) -> bool:
    """Whether ``token`` stands right before a verb that has no subject of its own (so it is
    that verb's subject, whatever the parser hung it on)."""
    if token.i + 1 >= token.sent.end:
        return False
    nxt = token.nbor(1)
    return nxt.pos_ == "VERB" and not any(c.dep_ in {"nsubj", "nsubjpass"}
                                          for c in nxt.children)


def _name_of(token: Any, known: set[str]) -> str | None:
    text = token.text
    if text in known or PLAYER_ID.match(text):
        return text
    if token.pos_ == "PROPN" or (token.ent_type_ in {"PERSON", "ORG", "NORP"} and
                                 token.pos_ != "PRON"):
        parts = [c.text for c in token.lefts if c.dep_ == "compound" and c.pos_ == "PROPN"
                 and c.is_alpha and c.sent.start == token.sent.start]
        return " ".join([*parts, text])
    lemma = token.lemma_.lower()
    if token.pos_ in {"NOUN", "PROPN"} and (lemma in PERSON_NOUNS or lemma in
                                            load_lexicon().roles) \
            and lemma not in NOT_CHARACTER_NOUNS and not token._.mg_place:
        owner = _possessor(token)
        return f"{owner} {lemma}" if owner else lemma
    return None


def _possessor(token: Any) -> str | None:
    """"his defender", "Wen's defender": the possessive before a role noun, as written (the
    parser may hang it on the noun or, when it glues the noun to a verb as a compound, on
    that verb)."""
    holders = [c for c in token.lefts if c.dep_ == "poss"]
    if not holders and token.dep_ == "compound":
        holders = [c for c in token.head.lefts if c.dep_ == "poss" and c.i < token.i]
    if not holders:
        return None
    owner = holders[-1]
    mark = next((c.text for c in owner.children if c.dep_ == "case"), "")
    return owner.text.lower() if owner.pos_ == "PRON" else owner.text + mark


def _owns_next_role(token: Any) -> bool:
    """A possessive name before a role noun ("Wen" of "Wen's defender"): not a doer."""
    return token.dep_ == "poss" and token.i + 2 < token.sent.end and any(
        t.lemma_.lower() in load_lexicon().roles for t in token.doc[token.i + 1:token.i + 3])


@dataclass
class _Roles:
    """What a verb's dependents say: the object character (``receives_thing`` when it is the
    ``to`` receiver or dative of a handed thing rather than the one acted on), the
    prepositional targets, temporal links and the handed thing's noun (``ball``, ``cup``)."""

    obj: str | None
    targets: list[Target]
    temporal: list[tuple[str, str | None]]
    receives_thing: bool = False
    thing: str | None = None
    obj_token: int = -1


def _passive_object(verb: Any, state: _State, s_index: int, known: set[str],
                    exclude: set[str]) -> tuple[str | None, int, list[Any]]:
    """A passive verb's object character and its token (the one screened, guarded, ...; None,
    -1 when not found) and the passive subjects, which count among the verb's objects."""
    obj: str | None = None
    obj_token = -1
    patients = [c for c in verb.children if c.dep_ == "nsubjpass"]
    if patients and patients[0].lower_ in {"who", "that"} and verb.dep_ == "relcl":
        mention = _relative_head(verb, state, s_index, known)   # "Sam, who is guarded by"
        if mention is not None and not mention.is_group and mention.name not in exclude:
            obj, obj_token = mention.name, verb.head.i
    elif not patients and verb.dep_ in {"acl", "advcl"} and state.last_subjects and \
            state.last_subjects[-1] not in exclude:
        obj = state.last_subjects[-1]        # "Marcus dribbles ..., guarded by D1"
    return obj, obj_token, patients


def _object_and_targets(verb: Any, sent: Any, state: _State, s_index: int, known: set[str],
                        exclude: set[str], action_ids: set[int], repaired: bool) -> _Roles:
    """The object character (an interaction), the prepositional targets, and the temporal
    links found in prepositions that govern another action ("after A3 screens")."""
    obj: str | None = None
    obj_token = -1
    receives_thing = False
    thing: str | None = None
    targets: list[Target] = []
    temporal: list[tuple[str, str | None]] = []
    lemma = _action_lemma(verb)
    objects = [c for c in verb.children if c.dep_ in {"dobj", "dative", "obj", "iobj"}
               and c.pos_ != "ADP"]
    agent = _passive_agent(verb)
    if agent is not None:         # "D2 is screened by A4": D2 is the one screened
        obj, obj_token, patients = _passive_object(verb, state, s_index, known, exclude)
        objects += patients
    if repaired and verb.i + 1 < sent.end:
        objects.append(verb.nbor(1))
    for child in objects:
        mention = _character_of(child, state, s_index, known, role="object", exclude=exclude)
        if repaired and child.i == verb.i + 1 and _name_of(child, known) not in (None, *exclude):
            # "D1 and D2 trap A1": the parser made A1 a conjunct of D1, not a group with it
            mention = _Mention(_name_of(child, known))
        if mention is not None and not mention.is_group:
            if obj is None:
                obj, obj_token = mention.name, child.i
                receives_thing = child.dep_ in {"dative", "iobj"}
        elif mention is None and child.pos_ == "NOUN" and thing is None:
            thing = child.lemma_.lower()
    if obj is None and state.verb_terminal in MOVE_TERMINALS:
        # "drives baseline", "cuts middle": a court place as the object of a move is its way
        targets += [Target("along", _noun_phrase(c), token=c.i) for c in verb.children
                    if c.dep_ in {"dobj", "npadvmod"} and c._.mg_place]
    if verb.dep_ == "relcl" and verb.head._.mg_place and any(
            c.lower_ == "where" for c in verb.children):
        # "dribbles to the left wing, where he hands it off": it happens there
        targets.append(Target("at", _noun_phrase(verb.head), token=verb.head.i))
    preps = _verb_preps(verb, sent, objects, agent, lemma, action_ids,
                        state.verb_terminal == "pass")
    for prep in preps:
        inner = [t for t in prep.subtree if t.i in action_ids and t.i != verb.i]
        if inner and prep.lemma_.lower() in CLAUSE_PREPS:
            temporal.append((prep.lemma_.lower(), _lemma(inner[0])))
            continue
        pobjs = [c for c in prep.children if c.dep_ == "pobj"] or _stray_pobj(prep, known)
        for pobj in pobjs:
            for node in [pobj, *pobj.conjuncts]:
                if node.i in action_ids or (node.i + 1 in action_ids and node.i != pobj.i):
                    continue
                name = _name_of(node, known)
                mention = _Mention(name) if name else _character_of(
                    node, state, s_index, known, role="object", exclude=exclude)
                if mention is not None and not mention.is_group:
                    if obj is None and (prep.lemma_.lower() == "to" and _hands_over(lemma, state)
                                        or prep.lemma_.lower() == "on"
                                        and lemma in {"screen", "block", "pick"}):
                        obj, obj_token = mention.name, node.i
                        receives_thing = prep.lemma_.lower() == "to"
                    else:
                        targets.append(Target(prep.lemma_.lower(), mention.name, True))
                    continue
                if node.pos_ in {"NOUN", "PROPN"} or node._.mg_place:
                    name = _noun_phrase(node)
                    targets.append(Target(prep.lemma_.lower(), name, token=node.i))
                    state.objects.append(name)
    if obj is None:
        obj, obj_token, receives, more = _receiver_fallback(verb, state, lemma, known, exclude,
                                                            action_ids)
        receives_thing = receives_thing if receives is None else receives
        targets += more
    return _Roles(obj, targets, temporal, receives_thing, thing, obj_token)


def _receiver_fallback(verb: Any, state: _State, lemma: str, known: set[str], exclude: set[str],
                       action_ids: set[int]) -> tuple[str | None, int, bool | None, list[Target]]:
    """A verb's object character when its own words gave none: a pass's receiver the parser
    made the subject of a participle, else a hand-over's stray receiver with its places.
    (object, its token, whether it receives the thing (None: no hand-over looked at), targets)."""
    obj: str | None = None
    obj_token = -1
    if state.verb_terminal == "pass":
        # "finds the shooting guard streaking down the left side": the parser makes the
        # receiver the subject of the participle
        obj, obj_token = next(((_name_of(n, known), n.i) for c in verb.children
                               if c.dep_ in {"ccomp", "xcomp", "advcl"} and c.tag_ == "VBG"
                               for n in c.children if n.dep_ == "nsubj"
                               and _name_of(n, known) not in (None, *exclude)), (None, -1))
    if obj is None and _hands_over(lemma, state):
        obj, obj_token = _stray_receiver(verb, action_ids, known)
        targets = []
        if obj is not None:     # "sends it to A3 on the other wing", A3 tagged a verb
            targets = [Target(g.lemma_.lower(), _noun_phrase(p), token=p.i)
                       for g in verb.doc[obj_token].children if g.dep_ == "prep"
                       for p in g.children if p.dep_ == "pobj" and p._.mg_place]
        return obj, obj_token, obj is not None, targets
    return obj, obj_token, None, []


def _verb_preps(verb: Any, sent: Any, objects: list[Any], agent: Any, lemma: str,
                action_ids: set[int], pass_verb: bool = False) -> list[Any]:
    """The prepositions that belong to ``verb``, wherever the parser hung them (on the
    verb, on an earlier verb, on a preposition's noun, on the ball, on a particle, on the
    action noun of a light verb)."""
    preps = [t for t in sent if (t.dep_ in {"prep", "agent"} or t.dep_ == "dative"
                                 and t.pos_ == "ADP")         # "gives the keys to the boy"
             and (t.head.i in action_ids or t.head.i < verb.i < t.i)
             and _nearest_action(t, action_ids) == verb.i
             and not (agent is not None and t.dep_ == "agent")]
    # "to Pia on the other wing", "off a screen from Omar": the parser hangs the second
    # preposition on the first one's noun
    seen = {t.i for t in preps}
    preps += [g for p in list(preps) for n in p.children if n.dep_ == "pobj"
              for g in n.children if g.dep_ == "prep" and g.lemma_.lower() != "of"
              and g.i not in seen and _nearest_action(g, action_ids) == verb.i]
    # "flashes from the right block to the free throw line": "to" hung on "from"
    seen = {t.i for t in preps}
    preps += [g for p in list(preps) for g in p.children if g.dep_ == "prep"
              and g.i not in seen and _nearest_action(g, action_ids) == verb.i]
    # "gets the ball from A1": the parser hangs the preposition on the object (and on
    # the receiver of a pass verb: "feeds the center on the left block")
    seen = {t.i for t in preps}
    preps += [g for c in objects if c.dep_ == "dobj" and (c.lemma_.lower() in BALL_NOUNS
                                                          or pass_verb)
              for g in c.children if g.dep_ == "prep" and g.lemma_.lower() != "of"
              and g.i not in seen and _nearest_action(g, action_ids) == verb.i]
    preps += [g for c in verb.children if c.dep_ in {"prt", "advmod"} for g in c.children
              if g.dep_ == "prep"]                  # "passes it back to A1", "over to A3"
    if lemma != _lemma(verb):   # "sets a screen on D2": the noun carries the prepositions
        preps += [g for c in objects if c.lemma_.lower() in ACTION_NOUNS for g in c.children
                  if g.dep_ == "prep"]
    return preps


def _stray_pobj(prep: Any, known: set[str]) -> list[Any]:
    """The object of a preposition the parser left without one ("to the small forward",
    the role hung on the verb as an adverb): the name right after it (past a "the")."""
    nxt = prep.i + 1
    while nxt < prep.sent.end and prep.doc[nxt].pos_ == "DET":
        nxt += 1
    if nxt < prep.sent.end and _name_of(prep.doc[nxt], known) and \
            prep.doc[nxt].dep_ not in {"pobj", "nsubj"}:
        return [prep.doc[nxt]]
    return []


def _stray_receiver(verb: Any, action_ids: set[int], known: set[str]) -> tuple[str | None, int]:
    """"sends it to A3", parsed with "to" an auxiliary and "A3" a verb: the name after the
    "to" that follows the verb (before the next action) receives the ball."""
    end = min([i for i in action_ids if i > verb.i and not PLAYER_ID.match(
        verb.doc[i].text)] + [verb.sent.end])
    for token in verb.doc[verb.i + 1:end]:
        if token.lower_ == "to":
            for candidate in token.doc[token.i + 1:min(token.i + 3, verb.sent.end)]:
                name = _name_of(candidate, known)
                if name is not None:
                    return name, candidate.i
                if candidate.pos_ != "DET":
                    break
    return None, -1


def _nearest_action(token: Any, action_ids: set[int]) -> int:
    """The action a preposition belongs to: the nearest action before it in the text. The
    small parser often hangs "from the wing" on the first of two verbs ("catches ... and
    shoots from the wing")."""
    before = [i for i in action_ids if i < token.i]
    if before:
        return max(before)
    # "At the top of the key she passes": the first action after the place (the small
    # parser may hang "she passes" on "key" as a relative clause: still the action)
    place_end = max([c.i for c in token.children if c.dep_ == "pobj"] + [token.i])
    after = [i for i in action_ids if i > place_end]
    return min(after) if after else token.head.i


def _noun_phrase(token: Any) -> str:
    """"the free throw line" -> "free throw line" (modifiers kept, determiners dropped); a
    court place the lexicon's rules merged is said as written ("top of the key")."""
    if token._.mg_place:
        other = any(c.lower_ in {"other", "opposite"} for c in token.children) or (
            token.i > 0 and token.doc[token.i - 1].lower_ in {"other", "opposite"})
        return f"other {token._.mg_place}" if other else token._.mg_place
    parts = [t.text.lower() for t in token.subtree if t.i < token.i
             and t.dep_ in {"compound", "amod", "nmod"} and t.pos_ in {"NOUN", "ADJ", "PROPN"}]
    return " ".join([*parts, token.lemma_.lower()])
