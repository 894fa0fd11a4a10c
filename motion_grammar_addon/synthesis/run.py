"""``synthesize``: diagram + library + grammar -> the most plausible scene found (plan@1).

Steps: load and analyse the diagram (an infeasible one is refused here, before sampling);
compile the problem; bootstrap every player's parse tree with g_user = 0 (or take the earlier
plan's structures for ``init``); instantiate clips with the guided proposal; run a short cold
chain in-process (an incremental update is usually feasible here, without starting worker
processes); then parallel tempering until a feasible scene has been polished, the time limit
passes, or the caller cancels. The best sample (fewest violations, then lowest -log P) wins.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import SynthesisError
from ..cancel import CancelToken
from ..scene.evaluate import SceneMotion, evaluate_plan
from ..scene.ball import ball_path
from ..scene.poses import player_motions
from .check import check_plan
from .features import LibraryFeatures
from .mcmc import Chain, SceneEval, fill_clips, list_terminals
from .plan import build_plan, init_structures, read_plan, set_ball
from .plausibility import Context, build_factors, scene_end
from .problem import Problem, compile_problem
from .state import make_player_state, map_anchors
from ..progress import ProgressFn
from .tempering import round_progress, run_tempering
from .timing import locomotion_pace
from .violations import Tolerances
from .weights import Weights

log = logging.getLogger(__name__)


@dataclass
class SynthesisResult:
    plan: dict
    violations: list[dict]
    feasible: bool
    seconds: float
    neg_log_p: float
    stats: dict = field(default_factory=dict)
    scene: SceneMotion | None = None   # the plan evaluated once (poses, ball, events)

    def summary(self) -> dict:
        return {"feasible": self.feasible, "violations": self.violations,
                "seconds": round(self.seconds, 3), "neg_log_p": round(self.neg_log_p, 4)}


WARM_ROUNDS = 3   # in-process rounds (3 outer iterations each) before starting chain processes


def library_features(library) -> LibraryFeatures:
    """Per-terminal feature arrays of a library (about 30 ms for the SNU library)."""
    return LibraryFeatures(library)


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _resolve(diagram, library, grammar):
    from ..grammar import load_grammar
    from ..library import load_library
    from ..tactics import load_diagram
    library_ref = "library"
    if isinstance(library, (str, Path)):
        library_ref = str(library)
        library = load_library(library)
    else:
        library_ref = getattr(library, "source", None) or "library"
    if isinstance(grammar, (str, Path)):
        grammar = load_grammar(grammar)
    if isinstance(diagram, (str, Path, dict)):
        diagram = load_diagram(diagram)
    return diagram, library, grammar, str(library_ref)


def _bootstrap_player(ctx, grammar, players, i, rng):
    """A bootstrapped string (g_user = 0) with guided clips. Strings with an interaction the
    diagram does not ask for (a screen as the move after a pass, an extra pass) are only
    a fallback: list jumps never delete such tokens, so a start with one keeps the
    extra-action violation until some Q_S happens to regrow exactly that subtree."""
    from ..grammar.bootstrap import bootstrap
    from ..grammar.pattern import g_user
    spec = ctx.problem.players[i]
    pattern = spec.pattern if spec.pattern is not None else ""
    last = None
    fallback = None
    for _ in range(20):
        tree = bootstrap(grammar, spec.start_symbol, pattern, rng)
        tokens = tuple(tree.leaves())
        missing = [t for t in tokens if not ctx.features.has(t)]
        if missing:
            last = missing
            continue
        if map_anchors(spec, tokens)[1].size:
            fallback = fallback or (tree, tokens)
            continue
        fallback = (tree, tokens)
        break
    if fallback is None:
        raise SynthesisError(f"no action string for {spec.id} avoids terminals without clips "
                             f"({', '.join(sorted(set(last or [])))})", where=f"player {spec.id}",
                             hint="add clips of those terminals to the library")
    tree, tokens = fallback
    g = g_user(spec.pattern, tokens) if spec.pattern is not None else 0
    return fill_clips(ctx, players, i, tree, tokens, [-1] * len(tokens), g, rng)


RUN_PATH_LENGTH = 3.0   # m: drawn paths at least this long start as runs


START_SEAM_WEIGHT = 4.0   # nats per normalised transition cost for a clip the start adds
#                           (sharper than the sampler's 1 / w_smooth: nothing else in the
#                           start looks at seams, and a popping seam is slow to fix later)


def _with_guided_clip(ctx, players: list, i: int, tree, tokens: tuple, clips: np.ndarray,
                      k: int, rng):
    """Player ``i`` with string ``tokens`` whose clip at slot k (a new token) is drawn from
    Q_I's guided distribution in the context of the other clips and players."""
    from .proposals import clip_distribution, sample_index
    feats = ctx.features
    spec = ctx.problem.players[i]
    g = players[i].g_user
    tmp_state = make_player_state(spec, feats, tree, tokens, clips, g, ctx.problem)
    tmp = list(players)
    tmp[i] = tmp_state
    probs = clip_distribution(ctx, tmp, i, k, tokens[k], tmp_state.inst.context(k),
                              int(tmp_state.inst.start[k]))
    # a start, not a jump: also weigh how well each candidate joins its neighbours (the
    # smoothness term), so a clip appended after a pass does not pop at the seam
    index = feats.table(tokens[k]).index
    seam = np.zeros(index.shape[0])
    if k > 0:
        seam += feats.transition[clips[k - 1], index]
    if k + 1 < len(tokens):
        seam += feats.transition[index, clips[k + 1]]
    probs = probs * np.exp(-START_SEAM_WEIGHT * (seam - seam.min()))
    clips[k] = index[sample_index(rng, probs / probs.sum())]
    players[i] = make_player_state(spec, feats, tree, tokens, clips, g, ctx.problem)
    return players[i]


def _repeat_token(ctx, grammar, players: list, i: int, k: int, rng):
    """Player ``i`` with token ``k`` repeated (a list symbol: one more walk, guard, ...), the
    new clip drawn from the guided clip distribution; None when the grammar refuses it."""
    spec = ctx.problem.players[i]
    st = players[i]
    tokens = st.tokens[:k + 1] + (st.tokens[k],) + st.tokens[k + 1:]
    tree = grammar.parse(list(tokens), spec.start_symbol)
    if tree is None:
        return None
    return _with_guided_clip(ctx, players, i, tree, tokens, np.insert(st.clips, k + 1,
                                                                        st.clips[k]), k + 1, rng)


def grow_paths(ctx, grammar, chain_rep: frozenset, players: list, i: int, rng):
    """Greedy start for long drawn paths: duplicate a locomotion token of each path segment
    (the one covering the most ground, :func:`_ground_token`) until its clips cover the path
    length (bootstrap strings are the shortest valid ones)."""
    feats = ctx.features
    spec = ctx.problem.players[i]
    st = players[i]
    for j, seg in enumerate(spec.segments):
        if seg.path is None:
            continue
        gait = next((ctx.problem.gaits[e] for e in seg.elements if e in ctx.problem.gaits),
                    None)
        if gait != "walk" and feats.has("run") and (gait == "run" or
                                                     seg.cum[-1] >= RUN_PATH_LENGTH):
            # a long drawn path is run, not walked (the start is only a start: Q_S and the
            # list jumps may still change it)
            lo, hi = st.segment_tokens(j)
            tokens = tuple("run" if (lo <= k < hi and t == "walk") else t
                           for k, t in enumerate(st.tokens))
            if tokens != st.tokens:
                tree = grammar.parse(list(tokens), spec.start_symbol)
                if tree is not None:
                    clips = st.clips.copy()
                    run_table = feats.table("run")
                    for k in range(lo, hi):
                        if st.tokens[k] == "walk":
                            clips[k] = run_table.index[int(rng.integers(run_table.size))]
                    st = make_player_state(spec, feats, tree, tokens, clips, st.g_user,
                                           ctx.problem)
                    players[i] = st
        feint = j < len(spec.anchors) and spec.anchors[j].kind == "feint"
        for _ in range(40):
            if j < st.anchor_tok.shape[0] and st.anchor_tok[j] < 0:
                break
            lo, hi = st.segment_tokens(j)
            if j < st.anchor_tok.shape[0] and not feint:
                hi -= 1                      # the anchor token (a feint runs its own path)
            loco = [k for k in range(lo, hi) if st.tokens[k] in chain_rep
                    and _median_step(feats, st.tokens[k]) >= MIN_GROUND_STEP]
            covered = float(np.hypot(*feats.advance[st.clips[lo:hi], :2].T).sum())
            if covered >= seg.cum[-1] - 0.4:
                break
            if not loco:
                # only tokens that stand (idle): one of them walks or runs the path instead
                st = _moving_token(ctx, grammar, players, i, lo, hi, chain_rep,
                                   "run" if seg.cum[-1] >= RUN_PATH_LENGTH else "walk", rng)
            else:
                st = _repeat_token(ctx, grammar, players, i,
                                   _ground_token(feats, st.tokens, loco), rng)
            if st is None:
                break
    return players[i]


MIN_GROUND_STEP = 0.1   # m: list tokens whose median clip moves less (idle) cover no path


def _median_step(feats, terminal: str) -> float:
    return float(np.median(feats.table(terminal).step)) if feats.has(terminal) else 0.0


def _moving_token(ctx, grammar, players: list, i: int, lo: int, hi: int, chain_rep,
                  gait: str, rng):
    """Player ``i`` with the last standing list token of tokens [lo, hi) turned into
    ``gait`` (or the other of run and walk), its clip from the guided distribution; None
    when there is none or the grammar refuses. A drawn path whose start string only idles
    there was repeated idle by idle (40 idles, 13 s, for a 1.3 m feint path: the give and go
    of the blind tuning set), a start no chain recovered from."""
    st = players[i]
    spec = ctx.problem.players[i]
    standing = [k for k in range(lo, hi) if st.tokens[k] in chain_rep]
    for k in reversed(standing):
        for t in (gait, "walk" if gait == "run" else "run"):
            if not ctx.features.has(t):
                continue
            tokens = st.tokens[:k] + (t,) + st.tokens[k + 1:]
            tree = grammar.parse(list(tokens), spec.start_symbol)
            if tree is not None:
                return _with_guided_clip(ctx, players, i, tree, tokens, st.clips.copy(), k,
                                         rng)
    return None


def _ground_token(feats, tokens: tuple[str, ...], loco: list[int]) -> int:
    """Which of the list tokens ``loco`` to repeat to cover a drawn path: the one whose
    terminal covers the most ground per clip (the library's median step), the last of
    equals. Repeating whatever list token comes last would grow a defender's path
    (``guard* (walk|run)* guard*``) out of slow guard shuffles, a start far from any
    scene that reaches the path's end in time."""
    steps = {t: _median_step(feats, t) for t in {tokens[k] for k in loco}}
    return max(reversed(loco), key=lambda k: steps[tokens[k]])


def _placeholder(ctx, i):
    """A one-frame stand-in used while players are bootstrapped one after another."""
    from ..grammar.tree import ParseNode
    spec = ctx.problem.players[i]
    return make_player_state(spec, ctx.features, ParseNode(spec.start_symbol), (), [], 0)


def initial_players(ctx, grammar, rng, init_plan: dict | None = None,
                    rep: frozenset | None = None) -> tuple[list, int]:
    """Bootstrapped (or earlier-plan) structures with guided clips; returns (players, reused)."""
    from ..grammar.pattern import g_user
    n = len(ctx.problem.players)
    players = [_placeholder(ctx, i) for i in range(n)]
    reused = {}
    if init_plan is not None:
        reused = init_structures(init_plan, ctx.problem, ctx.features.library, grammar)
    # offense first (defenders and passers aim at them), then defense
    order = sorted(range(n), key=lambda i: (ctx.problem.players[i].team != "offense", i))
    count = 0
    for i in order:
        spec = ctx.problem.players[i]
        if spec.id in reused:
            tokens, clips, tree = reused[spec.id]
            g = g_user(spec.pattern, tokens) if spec.pattern is not None else 0
            if g == 0:
                players[i] = make_player_state(spec, ctx.features, tree, tokens, clips, 0, ctx.problem)
                count += 1
                continue
        players[i] = _bootstrap_player(ctx, grammar, players, i, rng)
        if rep is not None:
            grow_paths(ctx, grammar, rep, players, i, rng)
    if rep is not None:
        wait_for_passes(ctx, grammar, players, reused_ids=set(reused), rng=rng)
        extend_to_cover(ctx, grammar, rep, players, reused_ids=set(reused), rng=rng)
    return players, count


RECEIVER_WAITS = ("idle", "walk")             # before a catch that would come too early
PASSER_WAITS = ("dribble", "pivot_left", "pivot_right", "idle")   # before a late release
SCREENER_WAITS = ("idle", "walk")             # before a screen the defender reaches late
DEFENDER_WAITS = ("guard",)                   # before a push that comes before the screen


def _insert_token(ctx, grammar, players: list, i: int, k: int, terminals, rng):
    """Player ``i`` with the first of ``terminals`` the grammar accepts inserted at token
    position ``k`` (its clip from the guided distribution); None when none fits."""
    feats = ctx.features
    spec = ctx.problem.players[i]
    st = players[i]
    for t in terminals:
        if not feats.has(t):
            continue
        tokens = st.tokens[:k] + (t,) + st.tokens[k:]
        tree = grammar.parse(list(tokens), spec.start_symbol)
        if tree is not None:
            clips = np.insert(st.clips, k, feats.table(t).index[0])
            return _with_guided_clip(ctx, players, i, tree, tokens, clips, k, rng)
    return None


def wait_for_passes(ctx, grammar, players: list, reused_ids, rng) -> None:
    """Greedy start: passes and screens in time order, a receiver whose catch would come
    before the ball can arrive waits first (an idle before the catch), a passer whose
    release would leave the ball hovering waits with it (a dribble or pivot before the
    pass), until the catch falls in the flight window; a screened defender pushing before
    the screen guards a little longer, a screener late for the push idles first
    (bootstrap strings are the shortest valid ones, so a first pass was usually caught
    before it was thrown)."""
    from .check import flight_window
    from .plan import event_ball
    feats, fps, tol = ctx.features, ctx.features.fps, ctx.tol
    problem = ctx.problem

    def frames(link):
        sp, sr = players[link.passer], players[link.receiver]
        kp, kr = int(sp.anchor_tok[link.passer_anchor]), int(sr.anchor_tok[link.receiver_anchor])
        if kp < 0 or kr < 0:
            return None
        d = float(np.linalg.norm(event_ball(feats, sr, kr) - event_ball(feats, sp, kp)))
        lo, hi = flight_window(d, fps, tol)
        return kp, kr, int(sp.inst.event_frame[kp]), int(sr.inst.event_frame[kr]), lo, hi

    def screen_frames(link):
        ss, sd = players[link.screener], players[link.defender]
        ks, kd = int(ss.anchor_tok[link.screener_anchor]), int(sd.anchor_tok[link.defender_anchor])
        if ks < 0 or kd < 0:
            return None
        slack = tol.synch_frames
        return ks, kd, int(ss.inst.event_frame[ks]), int(sd.inst.event_frame[kd]), -slack, slack

    # (frames of the link, early side, its waits, late side, its waits) in time order
    links = ([(frames, ln, ln.passer, PASSER_WAITS, ln.receiver, RECEIVER_WAITS)
              for ln in problem.passes]
             + [(screen_frames, ln, ln.screener, SCREENER_WAITS, ln.defender, DEFENDER_WAITS)
                for ln in problem.screens])
    links.sort(key=lambda x: (x[0](x[1]) or (0, 0, 0))[2])

    def partners_wait():
        for timing, link, first, first_waits, second, second_waits in links:
            for _ in range(12):
                got = timing(link)
                if got is None:
                    break
                k1, k2, t1, t2, lo, hi = got
                if t2 - t1 < lo and problem.players[second].id not in reused_ids:
                    if _insert_token(ctx, grammar, players, second, k2, second_waits,
                                     rng) is None:
                        break
                elif t2 - t1 > hi and problem.players[first].id not in reused_ids:
                    if _insert_token(ctx, grammar, players, first, k1, first_waits,
                                     rng) is None:
                        break
                else:
                    break

    partners_wait()
    if wait_for_steps(ctx, grammar, players, reused_ids, rng):
        partners_wait()          # a delayed screen or pass: its partner follows


STEP_WAITS = {"offense": ("idle", "walk"), "defense": ("guard",)}


def wait_for_steps(ctx, grammar, players: list, reused_ids, rng) -> bool:
    """Greedy start for the step order: the owners of an event element (a screen, a pass)
    that would happen before an element of an earlier step ends wait first (an idle, or a
    guard for a defender, before the event; moves are left to the order factor's guided
    pace: waiting before a double team's runs took seed 0 from 2 rounds to 27), until the order holds with half
    the tolerance to spare. True when anything waited. Without it a second screen of a
    later step (the back screen of the Spain pick and roll) came 20-25 frames before the
    first one, and no chain inserted the wait within 25 rounds."""
    from .timing import element_span, problem_pace
    problem, feats = ctx.problem, ctx.features
    pace, fps = problem_pace(problem, feats), feats.fps
    waited = False
    for before, after in problem.precedence:
        owners_b = {p for p, _ in problem.element_owner.get(before, [])}
        owners_a = problem.element_owner.get(after, [])
        if not owners_a or not owners_b or owners_b & {p for p, _ in owners_a}:
            continue
        for _ in range(12):
            sa = element_span(problem, players, before, pace, fps)
            sb = element_span(problem, players, after, pace, fps)
            if sa is None or sb is None or sa.hi_e - sb.lo_e <= 0.5 * ctx.tol.order_frames:
                break
            moved = False
            for p, where in owners_a:
                spec, st = problem.players[p], players[p]
                if spec.id in reused_ids:
                    continue
                if where >= 0:
                    continue         # a move: the order factor's guided pace times it
                k = int(st.anchor_tok[-1 - where])
                if k < 0:
                    continue
                if _insert_token(ctx, grammar, players, p, k, STEP_WAITS.get(spec.team, ()),
                                 rng) is not None:
                    moved = True
            if not moved:
                break
            waited = True
    return waited


COVER_TERMINALS = {"offense": ("idle", "walk", "dribble", "pivot_left", "pivot_right"),
                   "defense": ("guard", "walk")}
IDLE_SHARE = 0.75  # an offensive player without elements idles this often, else walks
# terminals of one right-recursive list of the basketball grammar (Moves, Defenses,
# Dribbles): a valid string ending with one of them stays valid with another appended
LIST_GROUPS = (frozenset({"run", "walk", "idle"}), frozenset({"dribble"}))
DEFENSE_GROUPS = (frozenset({"run", "walk", "guard"}),)


def _append_token(ctx, grammar, players: list, i: int, rng):
    """Player ``i`` with one more clip at the end of its string (what its role allows after
    its last action: idle or walk near its spot, dribble or pivot while holding the ball,
    guard for a defender), the clip drawn from the guided distribution; None when the
    grammar allows nothing more. The new state's tree is left for the caller to parse
    (:func:`extend_to_cover` parses once, after the last clip)."""
    feats = ctx.features
    spec = ctx.problem.players[i]
    st = players[i]
    order = list(COVER_TERMINALS.get(spec.team, ()))
    if spec.team == "offense" and rng.random() > IDLE_SHARE:
        order[0], order[1] = order[1], order[0]
    for t in order:
        if not feats.has(t):
            continue
        tokens = st.tokens + (t,)
        groups = DEFENSE_GROUPS if spec.team == "defense" else LIST_GROUPS
        listed = st.n and any(st.tokens[-1] in g and t in g for g in groups)
        if not listed and not grammar.recognises(list(tokens), spec.start_symbol):
            continue
        clips = np.append(st.clips, feats.table(t).index[0])
        return _with_guided_clip(ctx, players, i, None, tokens, clips, len(tokens) - 1, rng)
    return None


def extend_to_cover(ctx, grammar, rep, players, reused_ids, rng) -> None:
    """Greedy start: every player whose clips stop before the scene ends (its last event plus
    a tail, :func:`plausibility.scene_end`) gets more clips at the end of its string until
    it covers it; a player with no element at all starts here from nothing (bootstrap
    strings are the shortest valid ones, for such a player the empty one)."""
    from .plausibility import scene_end
    target = scene_end(ctx.problem, players, ctx.features.fps)
    for i, spec in enumerate(ctx.problem.players):
        if spec.id in reused_ids:
            continue
        st = players[i]
        grown = False
        for _ in range(80):
            if st.n and st.inst.num_frames >= target:
                break
            st = _append_token(ctx, grammar, players, i, rng)
            if st is None:
                break
            grown = True
        if grown:
            # one parse for the grown string (another grammar's lists may not allow what
            # the basketball ones do: then drop appended clips until it parses)
            st = players[i]
            keep = st.n
            tree = grammar.parse(list(st.tokens), spec.start_symbol)
            while tree is None and keep > 1:
                keep -= 1
                tree = grammar.parse(list(st.tokens[:keep]), spec.start_symbol)
            players[i] = make_player_state(spec, ctx.features, tree, st.tokens[:keep],
                                           st.clips[:keep], st.g_user, ctx.problem)


def trim_to_scene(ctx, grammar, players: list, frame_count: int) -> list:
    """Players without the trailing clips that would start after the scene's end (cut off
    anyway), where the shorter string is still one the grammar accepts."""
    out = list(players)
    for i, spec in enumerate(ctx.problem.players):
        st = out[i]
        keep = int(np.searchsorted(st.inst.start[:st.n], frame_count, side="left"))
        while 0 < keep < st.n:
            tree = grammar.parse(list(st.tokens[:keep]), spec.start_symbol)
            if tree is not None:
                out[i] = make_player_state(spec, ctx.features, tree, st.tokens[:keep],
                                           st.clips[:keep], st.g_user, ctx.problem)
                break
            keep += 1
    return out


def finished_plan(ctx, grammar, library, players: list, final, *, seed: int,
                  library_ref: str) -> tuple[dict, SceneMotion, list[dict]]:
    """The plan of the chosen scene (``final``: its evaluated factors), its ``SceneMotion``
    that the Blender side writes (every player's stitched, foot-locked motion from the
    plan's rounded rows; the ball path from the plan's unrounded twin: the poses the
    sampler timed the passes on), and its violations table: the sampler's rules plus what
    the finished plan shows frame by frame (``check_plan``: players moving, the ball's path), the
    numbers a user sees, which decide ``feasible``."""
    problem, feats = ctx.problem, ctx.features
    table = [v.to_json() for v in final.report()]
    frame_count = scene_end(problem, players, feats.fps)
    players = trim_to_scene(ctx, grammar, players, frame_count)
    common = dict(seed=seed, library_ref=library_ref, grammar_name=getattr(grammar, "name",
                                                                           "grammar"),
                  frame_count=frame_count)
    plan = build_plan(problem, feats, players, terms=final.term_totals(),
                      neg_log_p=final.energy, violations=table, feasible=not table,
                      weights=ctx.weights.to_dict(), tolerances=ctx.tol.to_dict(), **common)
    exact = build_plan(problem, feats, players, terms={}, neg_log_p=0.0, violations=[],
                       feasible=False, weights={}, tolerances={}, exact=True, **common)
    # the ball on the unrounded twin: only the ball holders' hands (no foot lock, which
    # leaves the arms alone), the poses the sampler timed the passes on
    set_ball(plan, ball_path(exact, library, headings=feats.clip_headings))
    # The poses, once, from the rounded rows the plan file holds: what a reader of the file
    # (``batch_render --plan``, a farm re-render) evaluates, so a render of the saved plan is
    # the render of this synthesis to the pixel. The ball is the plan's own rows.
    scene = evaluate_plan(plan, library,
                          players=player_motions(plan, library, headings=feats.clip_headings))
    seen = {(v["rule"], v["player"]) for v in table}
    table = table + [v for v in check_plan(plan, ctx.tol)
                     if (v["rule"], v["player"]) not in seen]
    plan["violations"], plan["feasible"] = table, not table
    return plan, scene, table


def synthesize(diagram, library, grammar="basketball", *, seed: int = 0,
               time_limit: float = 10.0, chains: int | None = None, init=None,
               progress: ProgressFn | None = None,
               cancel: CancelToken | None = None, weights: Weights | None = None,
               tolerances: Tolerances | None = None, processes: bool | None = None,
               until_feasible: bool = True,
               extra_factors: Callable[[Problem], list] | None = None,
               gaits: dict[int, str] | None = None,
               max_rounds: int | None = None) -> SynthesisResult:
    """Multi-level MCMC with parallel tempering (see the module docstring).

    ``chains`` defaults to the number of cores, at most 4 (one process per chain).
    ``until_feasible=False`` samples for the whole ``time_limit`` (benchmark curves).
    ``extra_factors(problem)`` returns more factors (the :class:`Factor` protocol) to add
    beside chapter 3's, e.g. chapter 5's word factor for scripts; ``gaits`` maps a move
    element to the locomotion its verb asks for ("walk" or "run"), which the start uses
    instead of running every long path. ``max_rounds`` stops sampling after that many
    rounds (warm-up included) whatever the clock says: a seeded run with a round budget
    and no binding time limit is the same on any machine under any load (tests use it)."""
    # Over 80 lines on purpose: the documented order of a run (resolve, analyse, warm-up,
    # tempering, polish, plan) with its stop rules side by side; seeded plans must stay bit-
    # identical.
    started = time.perf_counter()
    if chains is None:
        chains = max(1, min(4, os.cpu_count() or 1))
    cpu0 = _cpu()
    from ..tactics import analyse
    weights = weights or Weights()
    tol = tolerances or Tolerances()
    diagram, library, grammar, library_ref = _resolve(diagram, library, grammar)
    analysis = analyse(diagram, grammar)          # DiagramError: refused before sampling
    feats = library_features(library)
    problem = compile_problem(diagram, analysis, grammar)
    problem.fps = feats.fps
    problem.pace = locomotion_pace(feats)
    for spec in problem.players:
        if spec.pattern is not None:
            need = [sorted(e.symbols) for e in spec.pattern.elements
                    if not any(feats.has(s) for s in e.symbols)]
            if need:
                raise SynthesisError(
                    f"the library has no clip for {' / '.join(need[0])}, which the diagram "
                    f"needs", where=f"player {spec.id}",
                    hint="add labelled clips of that terminal to the library")
    ctx = Context(problem=problem, features=feats, weights=weights, tol=tol)
    factors = build_factors(problem, tol)
    problem.gaits = dict(gaits or {})
    if extra_factors is not None:
        factors += list(extra_factors(problem))
    rng = np.random.default_rng([seed, 12345])
    init_plan = read_plan(init) if init is not None else None
    players, reused = initial_players(ctx, grammar, rng, init_plan,
                                      rep=list_terminals(grammar, feats))
    cold = Chain(ctx, grammar, factors, players, np.random.default_rng([seed, 0]),
                 temperature=0.5, inner=20)
    # a short in-process warm-up: enough for most incremental updates
    warm_rounds = 0
    history = []
    while warm_rounds < WARM_ROUNDS:
        cold.run(3, should_stop=(lambda: cancel is not None and cancel.cancelled))
        warm_rounds += 1
        history.append((time.perf_counter() - started, cold.best_key[1], cold.best_key[0]))
        if progress is not None:
            progress(round_progress(warm_rounds, history[-1][0], time_limit, [cold.stats],
                                    cold.best_key, [cold.temperature]))
        if cold.best_key[0] == 0 or (cancel is not None and cancel.cancelled):
            break
        if time.perf_counter() - started > time_limit:
            break
        if max_rounds is not None and warm_rounds >= max_rounds:
            break
    out_of_rounds = max_rounds is not None and warm_rounds >= max_rounds
    if cold.best_key[0] == 0 and until_feasible:
        if not reused and not (cancel is not None and cancel.cancelled):   # a short polish
            cold.run(2, should_stop=(lambda: cancel is not None and cancel.cancelled))
        best_players, best_key = cold.best_players, cold.best_key
        stats = {"rounds": warm_rounds, "iterations": cold.stats.qi_proposed,
                 "acceptance": [cold.stats.acceptance()], "stopped_by": "feasible",
                 "history": history}
    elif ((cancel is not None and cancel.cancelled) or out_of_rounds
          or time.perf_counter() - started > time_limit):
        best_players, best_key = cold.best_players, cold.best_key
        stats = {"rounds": warm_rounds, "iterations": cold.stats.qi_proposed,
                 "acceptance": [cold.stats.acceptance()], "history": history,
                 "stopped_by": "cancelled" if cancel is not None and cancel.cancelled
                 else "rounds" if out_of_rounds else "time limit"}
    else:
        rep = list_terminals(grammar, feats)

        def fresh(r):
            return initial_players(ctx, grammar, r, None, rep=rep)[0]
        res = run_tempering(ctx, grammar, factors, players, seed=seed, chains=max(1, chains),
                            time_limit=time_limit, started=started, cancel=cancel,
                            progress=progress, first=cold, processes=processes,
                            polish_rounds=2 if until_feasible else 10 ** 9, fresh=fresh,
                            max_rounds=None if max_rounds is None else max_rounds - warm_rounds)
        best_players, best_key = res.best_players, res.best_key
        stats = {"rounds": res.rounds + warm_rounds,
                 "iterations": res.iterations + cold.stats.qi_proposed,
                 "acceptance": res.acceptance, "swaps": [res.swaps_accepted, res.swaps_proposed],
                 "history": history + res.history, "stopped_by": res.stopped_by,
                 "restarts": res.restarts}
    stats["sampling_seconds"] = time.perf_counter() - started
    stats["sampling_cpu_seconds"] = _cpu() - cpu0   # this process + joined chain processes
    if cancel is not None and cancel.cancelled:
        stats["stop_latency"] = time.perf_counter() - getattr(cancel, "cancelled_at", 0.0)
    final = SceneEval(ctx, factors, best_players)
    if not (cancel is not None and cancel.cancelled):
        # players whose clips stop before the scene ends (a late event moved the end) are
        # grown to cover it, as at the start; kept when that breaks nothing else
        grown = list(best_players)
        extend_to_cover(ctx, grammar, list_terminals(grammar, feats), grown, reused_ids=set(),
                        rng=np.random.default_rng([seed, 777]))
        if any(g is not b for g, b in zip(grown, best_players)):
            scene = SceneEval(ctx, factors, grown)
            if scene.viol <= final.viol:
                best_players, final = grown, scene
    cancelled = cancel is not None and cancel.cancelled
    plan, scene, table = finished_plan(ctx, grammar, library, best_players, final, seed=seed,
                                       library_ref=library_ref)
    feasible = not table
    seconds = time.perf_counter() - started
    if not feasible:
        log.warning("%s; returning the best scene so far, with %d violation(s)",
                    "cancelled" if cancelled else
                    f"no scene without violations within {time_limit:g} s", len(table))
    stats["seconds_to_best"] = seconds
    stats["reused_players"] = reused
    return SynthesisResult(plan=plan, violations=table, feasible=feasible,
                           seconds=time.perf_counter() - started, neg_log_p=final.energy,
                           stats=stats, scene=scene)
