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
import time
from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping

import numpy as np

from ..cancel import CancelToken
from ..errors import DiagramError, SynthesisError, TextError
from ..progress import Progress, ProgressFn
from ..scene.evaluate import SceneMotion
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


def play_problems(problems: Iterable, staging: Staging) -> list[Problem]:
    """Diagram problems (``problems.Problem``) as script problems: the same record, placed
    at the sentence and word its element was staged from and named by those words in
    front ("A1's shoot: A1 shoots while ..."); the diagram's own text and hint are kept
    as they are (a problem about no staged element is placed at sentence 1)."""
    out = []
    for problem in problems:
        if not isinstance(problem, Problem):
            problem = Problem(str(problem))
        step = staging.element_source(problem.element) if problem.element is not None \
            else None
        message = problem.message
        if step is not None:
            message = f"{staging.describe_element(problem.element, short=True)}: {message}"
        out.append(Problem(message, hint=problem.hint, element=problem.element,
                           player=problem.player, sentence=step["sentence"] if step else 0,
                           word=(step["word"] or None) if step else None, severity="error"))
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
    sentence; ``complete`` is a feasible scene with none missing. ``scene``: the plan
    evaluated once by the synthesiser (``SynthesisResult.scene``), what Blender writes."""

    plan: dict
    parsed: ParsedScript
    staging: Staging
    problems: list[Problem]
    feasible: bool
    seconds: float
    energy: float
    scene: SceneMotion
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
                    f"({step['motion']}) is not in the scene: the sampler did not place it "
                    "before the time limit (a pivot or pump fake has no diagram element; the "
                    "scene asks for it through factors.WithBallFactor)", severity="error",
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


@dataclass
class _Run:
    """One staged and sampled scene of the script under one labelling."""

    staging: Staging
    result: object              # synthesis.SynthesisResult
    labels: dict

    @property
    def energy(self) -> float:
        return _energy(self.result, self.staging)

    def better_than(self, other: "_Run") -> bool:
        """Feasible beats infeasible; else the lower -log P."""
        if self.result.feasible != other.result.feasible:
            return bool(self.result.feasible)
        return self.energy < other.energy


@dataclass
class _Sampler:
    """Stages the script under a labelling and samples its scene (what every relabelling
    jump repeats)."""

    parsed: ParsedScript
    mapper: VerbMapper
    library: object
    grammar: object
    scene: Mapping[str, tuple[float, float]] | None
    seed: int
    name: str
    progress: ProgressFn | None
    cancel: CancelToken | None

    def run(self, labels: dict, limit: float, init_plan: dict | None = None) -> _Run:
        from ..synthesis import synthesize
        staging = stage_script(self.parsed, self.mapper, self.scene, labels, name=self.name)
        try:
            result = synthesize(staging.diagram, self.library, self.grammar, seed=self.seed,
                                time_limit=limit, chains=2, init=init_plan,
                                progress=self.progress, cancel=self.cancel,
                                extra_factors=word_factors(staging, self.grammar),
                                gaits=staging.gaits)
        except DiagramError as exc:
            raise ScriptPlayError([p for p in staging.problems if p.severity == "error"]
                                  + play_problems(exc.problems or [exc.message], staging)) \
                from exc
        return _Run(staging, result, labels)


def _read(text: str, parsed: ParsedScript | None,
          known_characters: Iterable[str]) -> ParsedScript:
    """The script read (unless the caller read it), refused when nobody does anything."""
    if parsed is None:
        parsed = extract_script(text, known_characters=known_characters)
    if not any(c.actions for c in parsed.characters):
        raise TextError("the script has no action a character can perform",
                        hint="; ".join(str(p) for p in parsed.problems) or
                        "write sentences like 'A1 passes the ball to A2.'")
    return parsed


def _relabel(sampler: _Sampler, first: _Run, jumps: int, deadline: float,
             rng: np.random.Generator, cancel: CancelToken | None) -> tuple[_Run, dict]:
    """The Q_w jumps: redraw one uncertain verb's label from its posterior, re-stage and
    re-sample, accept by Metropolis-Hastings; returns the best scene and the counts."""
    best = current = first
    stats = {"proposed": 0, "accepted": 0}
    # Q_w redraws only uncertain verbs: a label the posterior gives >= 0.9 would be
    # proposed away rarely and accepted less (and each jump costs a whole re-sampling)
    choices = [k for k, v in first.labels.items() if len(v[3]) > 1 and v[1] < CERTAIN]
    if first.result.feasible and not choices:
        return best, stats
    for _ in range(jumps):
        if not choices or (cancel is not None and cancel.cancelled):
            break
        remaining = deadline - time.perf_counter()
        if remaining < 0.5:
            break
        key = choices[int(rng.integers(len(choices)))]
        label, p, post, allowed = current.labels[key]
        pick = int(rng.choice(len(allowed), p=post))
        if allowed[pick] == label:
            continue
        proposal = dict(current.labels)
        proposal[key] = (allowed[pick], float(post[pick]), post, allowed)
        stats["proposed"] += 1
        try:
            candidate = sampler.run(proposal, remaining / (jumps - stats["proposed"] + 1))
        except (TextError, SynthesisError) as exc:
            log.info("relabelling %s as %s gives no play: %s", key, allowed[pick], exc)
            continue
        # q(old | new) / q(new | old) = P(old label) / P(new label) under the same posterior
        log_q = math.log(max(p, 1e-12)) - math.log(max(float(post[pick]), 1e-12))
        delta = candidate.energy - current.energy
        if math.log(max(rng.random(), 1e-300)) < -delta + log_q:
            current = candidate
            stats["accepted"] += 1
            if candidate.better_than(best):
                best = candidate
    return best, stats


def _script_result(text: str, parsed: ParsedScript, run: _Run, clip_problems: list[Problem],
                   started: float, stats: dict) -> ScriptResult:
    """The plan with its ``text`` section, and every problem of reading, staging and the
    scene."""
    staging, result = run.staging, run.result
    scene_problems = [] if result.feasible else violation_problems(result.plan, staging)
    problems = parsed.problems + clip_problems + staging.problems + scene_problems
    plan = dict(result.plan)
    plan["text"] = {"script": text, "sentences": parsed.sentences,
                    "chains": parsed.to_json()["characters"], "choices": staging.choices,
                    "places": staging.places, "domain": staging.domain,
                    "f_word": round(staging.f_word_energy, 6),
                    **scene_factors(result.plan, staging).to_json(),
                    "problems": [p.to_dict() for p in problems]}
    return ScriptResult(plan=plan, parsed=parsed, staging=staging, problems=problems,
                        feasible=result.feasible, seconds=time.perf_counter() - started,
                        energy=run.energy, scene=replace(result.scene, plan=plan),
                        relabels=stats,
                        missing=missing_actions(parsed, staging, result.plan))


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
    started = time.perf_counter()
    if progress is not None:
        progress(Progress("reading the script", 0.0, stage="reading"))
    parsed = _read(text, parsed, known_characters)
    if mapper is None:
        mapper = VerbMapper(sorted(library.terminals()))
    labels = choose_labels(parsed, mapper, priors)
    clip_problems = _missing_clip_problems(parsed, labels, mapper, library)
    jumps = max(0, relabel_jumps)
    sampler = _Sampler(parsed, mapper, library, grammar, scene, seed, name,
                       progress, cancel)
    first = sampler.run(labels, time_limit * (0.6 if jumps else 1.0), init)  # most of the time
    best, stats = _relabel(sampler, first, jumps, started + time_limit,
                           np.random.default_rng(seed), cancel)
    return _script_result(text, parsed, best, clip_problems, started, stats)
