"""Chapter 5's scene factors evaluated on a plan: f_local and f_global (thesis 5.3.2).

Both are negative exponents of approximate errors, so they enter -log P as energies:

- **Local alignment.** For every two consecutive interactions shared by the same two
  characters (a pass, then a pass back), each character's path between them is the motion
  m from the first interaction to the second; with v, theta the translation and rotation of
  m(tau) - m(0) and tau its length, delta(c) = w_v |v - v'| + w_r |theta - theta'| +
  w_t |tau - tau'| compares the two characters' paths.
- **Global alignment.** Actions with a prepositional place ("to the door") are nodes; the
  graph joins every two of them with the straight-line distance between their places (the
  shortest path on an open floor); two actions are adjacent when their edge is in the
  minimum spanning tree. For an adjacent pair, v, theta is the transform between the
  characters' positions when the two actions end, v', theta' the transform between the two
  places (a place has no orientation, so theta' = theta and only the translation counts):
  eta(e) = w_v |v - v'| + w_r |theta - theta'|.

An action's frame is where its character comes nearest to the action's place after the
previous constrained action of that character (the plan does not record which clip acts
which verb). Weights are per metre, radian and second.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..synthesis.check import plan_fps
from ..synthesis.plausibility import Term
from ..synthesis.violations import Violation
from .staging import MOVE_LABELS, WITH_BALL_LABELS, Staging

W_V, W_R, W_T = 0.5, 0.5, 1.0


@dataclass
class SceneFactors:
    local: float
    global_: float
    edges: list[tuple[str, str, float]]        # (action, action, eta) of the spanning tree
    pairs: list[tuple[str, str, float]]        # (interaction, interaction, delta)

    def to_json(self) -> dict:
        return {"f_local": round(self.local, 6), "f_global": round(self.global_, 6),
                "global_edges": [{"a": a, "b": b, "eta": round(e, 6)} for a, b, e in self.edges],
                "local_pairs": [{"a": a, "b": b, "delta": round(d, 6)}
                                for a, b, d in self.pairs]}


def minimum_spanning_tree(points: np.ndarray) -> list[tuple[int, int]]:
    """Prim's algorithm on the complete graph of ``points`` with Euclidean weights."""
    n = len(points)
    if n < 2:
        return []
    dist = np.linalg.norm(points[:, None] - points[None], axis=2)
    inside = np.zeros(n, bool)
    inside[0] = True
    best = dist[0].copy()
    parent = np.zeros(n, int)
    edges = []
    for _ in range(n - 1):
        candidates = np.where(inside, np.inf, best)
        k = int(np.argmin(candidates))
        edges.append((int(parent[k]), k))
        inside[k] = True
        closer = dist[k] < best
        best = np.where(closer, dist[k], best)
        parent = np.where(closer & ~inside, k, parent)
    return edges


def _paths(plan: dict) -> dict[str, np.ndarray]:
    return {p["id"]: np.asarray(p["root_path"], float) for p in plan["players"]}


def _heading_change(path: np.ndarray, a: int, b: int) -> float:
    heading = np.unwrap(np.radians(path[:, 2]))
    return float(heading[b] - heading[a])


def global_alignment(plan: dict, staging: Staging) -> tuple[float, list]:
    paths = _paths(plan)
    nodes = []                                  # (label, player, place xy)
    for step in staging.steps:
        if step.get("place") is not None and step["player"] in paths:
            nodes.append(step)
    if len(nodes) < 2:
        return 0.0, []
    frames: dict[int, int] = {}
    last: dict[str, int] = {}
    for k, node in enumerate(nodes):
        path = paths[node["player"]]
        start = last.get(node["player"], 0)
        d = np.linalg.norm(path[start:, :2] - node["place"], axis=1)
        frames[k] = start + int(np.argmin(d))
        last[node["player"]] = frames[k]
    points = np.array([n["place"] for n in nodes], float)
    total, edges = 0.0, []
    for a, b in minimum_spanning_tree(points):
        pa, pb = paths[nodes[a]["player"]], paths[nodes[b]["player"]]
        v = pb[frames[b], :2] - pa[frames[a], :2]
        eta = W_V * float(np.linalg.norm(v - (points[b] - points[a])))
        total += eta
        edges.append((nodes[a]["label"], nodes[b]["label"], eta))
    return total, edges


def local_alignment(plan: dict, fps: float) -> tuple[float, list]:
    paths = _paths(plan)
    interactions = []                           # (frame_i, frame_j, i, j, name)
    events = plan.get("events", [])
    for e in events:
        if e["type"] == "release" and e.get("to"):
            catch = next((c for c in events if c["type"] == "catch" and c["player"] == e["to"]
                          and c["frame"] >= e["frame"]), None)
            if catch is not None:
                interactions.append((e["player"], catch["player"], e["frame"], catch["frame"],
                                     f"pass {e['player']}->{e['to']}"))
        if e["type"] == "screen":
            push = next((c for c in events if c["type"] == "push"), None)
            if push is not None:
                interactions.append((e["player"], push["player"], e["frame"], push["frame"],
                                     f"screen {e['player']}->{push['player']}"))
    total, pairs = 0.0, []
    for k, first in enumerate(interactions):
        pair = {first[0], first[1]}
        later = next((s for s in interactions[k + 1:] if {s[0], s[1]} == pair), None)
        if later is None:
            continue
        moves = []
        for who in sorted(pair):
            f0 = first[2] if first[0] == who else first[3]
            f1 = later[2] if later[0] == who else later[3]
            path = paths[who]
            moves.append((path[f1, :2] - path[f0, :2], _heading_change(path, f0, f1),
                          (f1 - f0) / fps))
        (v, th, tau), (v2, th2, tau2) = moves
        delta = (W_V * float(np.linalg.norm(v - v2)) + W_R * abs(th - th2)
                 + W_T * abs(tau - tau2))
        total += delta
        pairs.append((first[4], later[4], delta))
    return total, pairs


def scene_factors(plan: dict, staging: Staging) -> SceneFactors:
    local, pairs = local_alignment(plan, plan_fps(plan))
    global_, edges = global_alignment(plan, staging)
    return SceneFactors(local, global_, edges, pairs)


@dataclass
class WordFactor:
    """f_word inside the sampler: every locomotion token (walk, run, dribble) of the stretch
    that acts a verb costs -log P(token | verb), so "Alice walks" is walked, not run, unless
    the scene needs otherwise. Plugs into the synthesiser as one more factor (the same
    protocol as chapter 3's terms)."""

    player: int
    segment: int
    cost: dict[str, float]                      # terminal -> -log P(terminal | verb)
    label: str = "walk"
    element: int | None = None
    name: str = "word"

    @property
    def players(self) -> tuple[int, ...]:
        return (self.player,)

    def evaluate(self, ctx, players, report: bool = False) -> Term:
        st = players[self.player]
        if not st.anchors_ok(min(self.segment + 1, st.anchor_tok.shape[0])):
            return Term(0.0)
        lo, hi = st.segment_tokens(self.segment)
        energy, blame, moves = 0.0, [], 0
        for t in range(lo, hi):
            c = self.cost.get(st.tokens[t])
            moves += c is not None
            if c:
                energy += c
                blame.append((self.player, t, t + 1, c))
        # the script said how: most of the stretch must move that way (a third may differ)
        off = len(blame)
        bad = moves > 0 and off > max(1, moves // 3)
        table = None
        if report and bad:
            spec = ctx.problem.players[self.player]
            table = [Violation("word", spec.id, self.element, None, off, max(1, moves // 3),
                               "clips", f"locomotion other than the verb's '{self.label}'")]
        return Term(energy, blame, int(bad), table)


MISSING_WITH_BALL = 10.0     # energy per pivot or pump fake asked for and not in the scene
PIVOTS = ("pivot_left", "pivot_right")


@dataclass
class WithBallFactor:
    """A pivot or pump fake with the ball ("catches it, spins and lays it up"): the first
    of a stretch with the ball is staged as the holder's feint element, which the sampler
    anchors on pivot_left|pivot_right (docs/text.md); the script's word asks for its
    terminal in a stretch of the holder's string: a pivot's side in the stretch that ends
    at its own feint element, a pump fake (and a second pivot) in the one that ends at the
    holder's next pass or shot. Each one missing costs MISSING_WITH_BALL and is a
    violation, and the sampler's own list jumps (insert pivot_left / fake_shot, ...) place
    it where the grammar allows it. A pump fake needs a pivot before it in the grammar
    (Pivot -> PivotL Fake), so a pivot there already earns half (the chain has a way up)."""

    player: int
    segment: int
    wanted: dict[str, int]                      # terminal -> how many the script says
    element: int | None = None
    name: str = "with_ball"

    @property
    def players(self) -> tuple[int, ...]:
        return (self.player,)

    def evaluate(self, ctx, players, report: bool = False) -> Term:
        st = players[self.player]
        if not st.anchors_ok():
            return Term(0.0)
        lo, hi = st.segment_tokens(self.segment)
        have = list(st.tokens[lo:hi])
        energy, short = 0.0, []
        pivots = sum(have.count(p) for p in PIVOTS)
        for terminal, count in self.wanted.items():
            lack = max(0, count - have.count(terminal))
            if lack:
                short.append(terminal)
                energy += MISSING_WITH_BALL * lack
                if terminal == "fake_shot" and pivots:
                    energy -= 0.5 * MISSING_WITH_BALL
        if not short:
            return Term(0.0)
        blame = [(self.player, lo, max(hi, lo + 1), energy)]
        table = None
        if report:
            spec = ctx.problem.players[self.player]
            table = [Violation("with_ball", spec.id, self.element, None, len(short), 0,
                               "terminals", f"no {' or '.join(short)} where the script has "
                               "one")]
        return Term(energy, blame, 1, table)


def with_ball_wanted(staging: Staging) -> dict[tuple[str, int | None], dict[str, int]]:
    """(player, the pass or shot element the stretch ends at, None for the part's end) ->
    the pivots and pump fakes the script asks for there."""
    out: dict[tuple[str, int | None], dict[str, int]] = {}
    for step in staging.steps:
        if step["motion"] in WITH_BALL_LABELS:
            terminal = step["motion"]
            wanted = out.setdefault((step["player"], step.get("before_element")), {})
            wanted[terminal] = wanted.get(terminal, 0) + 1
    return out


def word_factors(staging: Staging, grammar="basketball") -> Callable[[object], list]:
    """``extra_factors`` for ``synthesize``: a WordFactor per staged locomotion verb and a
    WithBallFactor per stretch with pivots or pump fakes."""
    from ..tactics import analyse, load_diagram
    analysis = analyse(load_diagram(staging.diagram), grammar)
    # with the ball every step is a dribble: there the grammar decides, not the verb
    with_ball = with_ball_wanted(staging)
    dribbled = {seg.element for role in analysis.roles.values() for seg in role.segments
                if seg.element is not None and seg.holding}

    def build(problem) -> list:
        out = []
        for step in staging.steps:
            element = step.get("element")
            post = step.get("posterior") or {}
            if element is None or element in dribbled or not (set(post) & MOVE_LABELS) \
                    or staging.diagram["elements"][element]["type"] != "move":
                continue
            cost = {m: -float(np.log(max(post.get(m, 0.0), 1e-3))) for m in MOVE_LABELS}
            low = min(cost.values())
            cost = {m: c - low for m, c in cost.items()}     # the best label costs nothing
            label = min(cost, key=cost.get)
            for i, j in problem.element_owner.get(element, []):
                if problem.players[i].id == step["player"]:
                    out.append(WordFactor(i, j, cost, label, element))
        ids = [p.id for p in problem.players]
        for (player, before), wanted in with_ball.items():
            if player not in ids:
                continue
            i = ids.index(player)
            anchor = next((-1 - a for k, a in problem.element_owner.get(before, [])
                           if k == i and a < 0), None) if before is not None else None
            segment = anchor if anchor is not None else len(problem.players[i].anchors)
            out.append(WithBallFactor(i, segment, wanted, before))
        return out
    return build
