"""A script to a scene plan: read, stage, and sample with the multi-level MCMC (thesis 5.4).

The scene's plausibility adds chapter 5's factors to chapter 3's terms: -log P =
neg_log_p(synthesis) + w_word * sum -log P(m|w) + w_local * f_local + w_global * f_global
(``factors.py``). The first sample takes the most
probable motion label of every verb; a relabelling jump Q_w then redraws one verb's label
from its posterior (restricted to the labels its role allows), re-stages and re-samples the
scene (the inner Q_M/Q_I clip swaps are the synthesiser's), and accepts by the Metropolis-
Hastings rule with the proposal ratio of the two labels. The best scene found within the time
limit is returned; its plan is the same ``plan@1`` as ``synthesize`` writes, with a ``text``
section (script, per-verb choices, f_word) so the Blender side and batch rendering take it
unchanged.
"""

from __future__ import annotations

import logging
import math
import re
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

import numpy as np

from ..cancel import CancelToken
from ..errors import DiagramError, SynthesisError, TextError
from ..progress import Progress, ProgressFn
from .extract import extract_script
from .factors import scene_factors, word_factors
from .mapping import MotionPrior, VerbMapper
from .model import ParsedScript, Problem, script_problem
from .staging import WITH_BALL_LABELS, Staging, choose_labels, stage_script

log = logging.getLogger(__name__)
WORD_WEIGHT = 1.0
CERTAIN = 0.9            # P(label | verb) above which the relabelling jump leaves a verb
LOCAL_WEIGHT = 1.0
GLOBAL_WEIGHT = 1.0
# How the diagram checks name an element: "element 2 (shoot Jerry)", "element 0 (pass A1->A2)".
ELEMENT_REF = re.compile(r"element (\d+)(?: \([^()]*\))?")
PLAY_HINT = ("each problem names the sentence and the word it comes from: reword those "
             "sentences so that one player has the ball at a time (who passes to whom, who "
             "shoots last)")


class ScriptPlayError(TextError):
    """A script whose play cannot happen (two ball holders, a shot before the catch, ...).

    ``problems`` are the reasons in the script's words (as ``DiagramError.problems``, so the
    CLI and the Blender side list them); ``script_problems`` are the same as ``Problem``
    (sentence, word, message) for a panel that groups problems under their sentence."""

    def __init__(self, script_problems: list[Problem], hint: str = PLAY_HINT) -> None:
        self.script_problems = list(script_problems)
        self.problems = [str(p) for p in self.script_problems]
        n = len(self.problems)
        super().__init__(f"the script describes a play that cannot happen ({n} problem"
                         f"{'s' if n != 1 else ''})", hint=hint)


def in_script_words(message: str, staging: Staging, at: int | None = None) -> str:
    """A diagram message with every element named by the script words it came from:
    "element 2 (shoot Jerry) ends the ball" -> "'shoots' (Jerry's shoot, sentence 3) ends
    the ball"; element ``at`` (where the problem is placed) by its short name ("Jerry's
    shoot"); elements the staging does not know keep their diagram name."""
    def name(match: re.Match) -> str:
        index = int(match.group(1))
        return staging.describe_element(index, short=index == at) or match.group(0)
    return ELEMENT_REF.sub(name, message)


def play_problems(problems: Iterable, staging: Staging) -> list[Problem]:
    """Diagram problems (``problems.Problem``) as script problems: each at the sentence and
    word of its element, else of the first element it names (sentence 1 when none)."""
    out = []
    for problem in problems:
        element = getattr(problem, "element", None)
        message = problem.message if hasattr(problem, "message") else str(problem)
        if getattr(problem, "hint", ""):
            message = f"{message}. Fix: {problem.hint}"
        if element is not None and staging.element_source(element) is not None:
            message = f"{staging.describe_element(element, short=True)}: {message}"
        named = [element] if element is not None else []
        named += [int(m.group(1)) for m in ELEMENT_REF.finditer(message)]
        at = next((k for k in named if staging.element_source(k) is not None), None)
        first = staging.element_source(at) if at is not None else None
        out.append(script_problem(first["sentence"] if first else 0,
                                  first["word"] if first else "",
                                  in_script_words(message, staging, at), severity="error"))
    return out


def violation_problems(plan: dict, staging: Staging) -> list[Problem]:
    """Where an infeasible scene breaks a rule, at the sentence and word of the element
    (one problem per rule and element)."""
    out, seen = [], set()
    for v in plan.get("violations") or []:
        element = v.get("element")
        step = staging.element_source(element) if element is not None else None
        if step is None or (v.get("rule"), element) in seen:
            continue
        seen.add((v.get("rule"), element))
        detail = f"; {v['detail']}" if v.get("detail") else ""
        out.append(script_problem(step["sentence"], step["word"],
                           f"the scene breaks '{v.get('rule')}' for {step['character']}'s "
                           f"{step['verb']} ({float(v.get('value', 0)):.2f} {v.get('unit', '')}"
                           f", tolerance {float(v.get('tolerance', 0)):.2f}){detail}",
                           severity="error"))
    return out


@dataclass
class ScriptResult:
    """``missing``: the actions the script asks for that the scene does not act (a verb
    nobody does, a sentence with no verb, an action staged as nothing), each at its
    sentence; ``complete`` is a feasible scene with none missing."""

    plan: dict
    parsed: ParsedScript
    staging: Staging
    problems: list[Problem]
    feasible: bool
    seconds: float
    energy: float
    relabels: dict = field(default_factory=dict)
    missing: list[Problem] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.feasible and not self.missing


# Labels that are acted only through a diagram element (a still label is acted standing).
ACTED_LABELS = frozenset({"pass", "shoot", "layup", "screen", "push", "block", "guard",
                          "feint", "pivot_left", "pivot_right", "fake_shot"})


def missing_actions(parsed: ParsedScript, staging: Staging,
                    plan: dict | None = None) -> list[Problem]:
    """What the scene leaves out: the reader's errors (no subject, no verb), actions whose
    label needs an element the staging could not make, and pivots or pump fakes with the
    ball (no diagram element) that the ``plan``'s action string of the player lacks."""
    out = [p for p in parsed.problems if p.severity == "error"]
    defenders = {p["id"] for p in staging.diagram["players"] if p["team"] == "defense"}
    tokens = {p["id"]: list(p.get("action_string", [])) for p in (plan or {}).get("players",
                                                                                   [])}
    for step in staging.steps:
        if step["motion"] in WITH_BALL_LABELS:
            if plan is not None and step["motion"] in tokens.get(step["player"], []):
                tokens[step["player"]].remove(step["motion"])
            elif plan is not None:
                out.append(script_problem(
                    step["sentence"], step["word"], f"{step['character']}'s {step['verb']} "
                    f"({step['motion']}) is not in the scene: the diagram has no element for "
                    "it and the sampler did not place one", severity="error",
                    hint="animate again with another seed or a longer time limit"))
            continue
        # a defender's guard, block or push is acted by the grammar's defence, not an element
        if step.get("element") is None and step["motion"] in ACTED_LABELS and not (
                step["player"] in defenders and step["motion"] in {"guard", "block", "push"}):
            out.append(script_problem(step["sentence"], step["word"],
                                      f"{step['character']}'s {step['verb']} is not in the "
                                      f"scene (no {step['motion']} could be staged)",
                                      severity="error"))
    return out


def _as_progress(progress: ProgressFn | None) -> Callable[[object], None] | None:
    """The synthesiser's reports (a Progress, or a dict of numbers) as Progress records."""
    if progress is None:
        return None

    def forward(report: object) -> None:
        if isinstance(report, Progress):
            progress(report)
            return
        values = {k: float(v) for k, v in dict(report).items()
                  if isinstance(v, (int, float)) and not isinstance(v, bool)}
        progress(Progress("sampling the scene", stage="sampling", values=values))
    return forward


def _missing_clip_problems(parsed: ParsedScript, labels: Mapping, mapper: VerbMapper,
                           library) -> list[Problem]:
    """A verb whose own motion the library lacks (a small library without 'pass' clips) is
    acted by the nearest label the library has: say so instead of substituting silently."""
    missing = [t for t in (getattr(library, "missing_terminals", None) or [])
               if t not in mapper.labels]
    if not missing:
        return []
    full = VerbMapper(list(mapper.labels) + missing, vectors=mapper.vectors, tau=mapper.tau)
    out = []
    for (who, k), (label, *_rest) in labels.items():
        action = parsed.character(who).actions[k]
        wanted = full.best(action.phrase)
        if wanted in missing and wanted != label:
            out.append(script_problem(action.sentence, action.verb,
                               f"the library has no '{wanted}' clip; acted as '{label}' "
                               f"instead (add labelled {wanted} clips to the library)"))
    return out


def _energy(result, staging: Staging) -> float:
    """-log P of a scene: chapter 3's terms, the word factor and chapter 5's alignments."""
    factors = scene_factors(result.plan, staging)
    return (float(result.neg_log_p) + WORD_WEIGHT * staging.f_word_energy
            + LOCAL_WEIGHT * factors.local + GLOBAL_WEIGHT * factors.global_)


def animate_script(text: str, library, *, grammar="basketball",
                   scene: Mapping[str, tuple[float, float]] | None = None,
                   priors: Mapping[str, MotionPrior] | None = None, seed: int = 0,
                   time_limit: float = 5.0, relabel_jumps: int = 2,
                   mapper: VerbMapper | None = None, init: dict | None = None,
                   progress: ProgressFn | None = None, cancel: CancelToken | None = None,
                   name: str = "Script", known_characters: Iterable[str] = (),
                   parsed: ParsedScript | None = None) -> ScriptResult:
    """Plan for ``text`` (see the module docstring). ``init`` is an earlier plan of the same
    script (incremental update after an edit); ``known_characters`` always count as
    characters (those already in the scene); ``parsed`` is ``text`` already read (the
    Script panel reads once, for its places and for this)."""
    from ..synthesis import synthesize
    started = time.perf_counter()
    if progress is not None:
        progress(Progress("reading the script", 0.0, stage="reading"))
    if parsed is None:
        parsed = extract_script(text, known_characters=known_characters)
    sampling = _as_progress(progress)
    if not any(c.actions for c in parsed.characters):
        raise TextError("the script has no action a character can perform",
                        hint="; ".join(str(p) for p in parsed.problems) or
                        "write sentences like 'A1 passes the ball to A2.'")
    if mapper is None:
        mapper = VerbMapper(sorted(library.terminals()))
    rng = np.random.default_rng(seed)
    labels = choose_labels(parsed, mapper, priors)
    clip_problems = _missing_clip_problems(parsed, labels, mapper, library)
    jumps = max(0, relabel_jumps)
    first_share = 0.6 if jumps else 1.0      # the first scene gets most of the time

    def run(current_labels, limit, init_plan=None):
        staging = stage_script(parsed, mapper, scene, current_labels, name=name)
        try:
            result = synthesize(staging.diagram, library, grammar, seed=seed,
                                time_limit=limit, chains=2, init=init_plan,
                                progress=sampling, cancel=cancel,
                                extra_factors=word_factors(staging, grammar),
                                gaits=staging.gaits)
        except DiagramError as exc:
            raise ScriptPlayError([p for p in staging.problems if p.severity == "error"]
                                  + play_problems(exc.problems or [exc.message], staging)) \
                from exc
        return staging, result

    staging, result = run(labels, time_limit * first_share, init)
    best = (staging, result, labels)
    current = best
    stats = {"proposed": 0, "accepted": 0}
    # Q_w redraws only uncertain verbs: a label the posterior gives >= 0.9 would be
    # proposed away rarely and accepted less (and each jump costs a whole re-sampling)
    choices = [k for k, v in labels.items() if len(v[3]) > 1 and v[1] < CERTAIN]
    if result.feasible and not choices:
        jumps = 0
    for _ in range(jumps):
        if not choices or (cancel is not None and cancel.cancelled):
            break
        remaining = time_limit - (time.perf_counter() - started)
        if remaining < 0.5:
            break
        key = choices[int(rng.integers(len(choices)))]
        label, p, post, allowed = current[2][key]
        pick = int(rng.choice(len(allowed), p=post))
        if allowed[pick] == label:
            continue
        proposal = dict(current[2])
        proposal[key] = (allowed[pick], float(post[pick]), post, allowed)
        stats["proposed"] += 1
        try:
            staging2, result2 = run(proposal, remaining / (jumps - stats["proposed"] + 1))
        except (TextError, SynthesisError) as exc:
            log.info("relabelling %s as %s gives no play: %s", key, allowed[pick], exc)
            continue
        # q(old | new) / q(new | old) = P(old label) / P(new label) under the same posterior
        log_q = math.log(max(p, 1e-12)) - math.log(max(float(post[pick]), 1e-12))
        delta = _energy(result2, staging2) - _energy(current[1], current[0])
        if math.log(max(rng.random(), 1e-300)) < -delta + log_q:
            current = (staging2, result2, proposal)
            stats["accepted"] += 1
            if (not best[1].feasible and result2.feasible) or (
                    result2.feasible == best[1].feasible
                    and _energy(result2, staging2) < _energy(best[1], best[0])):
                best = current
    staging, result, _ = best
    scene_problems = [] if result.feasible else violation_problems(result.plan, staging)
    missing = missing_actions(parsed, staging, result.plan)
    plan = dict(result.plan)
    plan["text"] = {"script": text, "sentences": parsed.sentences,
                    "chains": parsed.to_json()["characters"], "choices": staging.choices,
                    "places": staging.places, "domain": staging.domain,
                    "f_word": round(staging.f_word_energy, 6),
                    **scene_factors(result.plan, staging).to_json(),
                    "problems": [p.to_dict() for p in parsed.problems + clip_problems
                                 + staging.problems + scene_problems]}
    return ScriptResult(plan=plan, parsed=parsed, staging=staging,
                        problems=parsed.problems + clip_problems + staging.problems
                        + scene_problems,
                        feasible=result.feasible, seconds=time.perf_counter() - started,
                        energy=_energy(result, staging), relabels=stats,
                        missing=missing)
