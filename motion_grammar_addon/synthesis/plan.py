"""``motion-grammar/plan@1``: write the synthesised scene, read one back for ``--init``.

The plan is the only thing the Blender side reads, and complete enough to check the result
without the engine: per player the action string, parse tree, clips with their scene frames,
source ranges and root placements, and the root path of every scene frame; the events with
frames and positions; the ball per frame; the plausibility terms and the violations table.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from ..errors import LibraryError, SynthesisError

FORMAT = "motion-grammar/plan@1"
log = logging.getLogger(__name__)


def _r(x: float, nd: int = 4) -> float:
    return round(float(x), nd)


def clip_rows(lib_clips, st, ks, shift: int = 0, exact: bool = False) -> list[dict]:
    """plan@1 ``clips`` rows of the state's clips ``ks`` (scene frames moved by -``shift``);
    ``exact``: placements not rounded (the in-memory plan the ball is evaluated on)."""
    out = []
    for k in ks:
        clip = lib_clips[int(st.clips[k])]
        s, e = int(st.inst.start[k]) - shift, int(st.inst.start[k + 1]) - 1 - shift
        place = st.inst.place[k]
        x, y, h = float(place[0]), float(place[1]), math.degrees(place[2])
        if not exact:
            x, y, h = _r(x), _r(y), _r(h, 3)
        out.append({"clip_id": clip.clip_id, "terminal": st.tokens[k],
                    "start_frame": s, "end_frame": e,
                    "source": clip.source, "source_start": int(clip.start),
                    "source_end": int(clip.end), "x": x, "y": y, "heading_deg": h})
    return out


def root_rows(path: np.ndarray, first: int, count: int, exact: bool = False):
    """plan@1 ``root_path`` rows of scene frames ``first .. first + count - 1`` (the last
    frame of ``path`` held beyond its end); ``exact``: an unrounded array."""
    rows = path[np.minimum(np.arange(first, first + count), path.shape[0] - 1)]
    if exact:
        return np.column_stack([rows[:, :2], np.degrees(rows[:, 2])])
    return np.column_stack([np.round(rows[:, :2], 4),
                            np.round(np.degrees(rows[:, 2]), 3)]).tolist()


HAND_REACH = 4   # frames either side of a frame that its held ball reads: the hand ease
#                  (scene.ball.HAND_SWITCH_FRAMES // 2; a test holds them together)


def event_window(start: np.ndarray, k: int, f: int) -> tuple[int, int]:
    """Clips [j0, j1] of a player (clip starts ``start``, n + 1 of them) whose plan entries
    decide the held ball at frame ``f`` of clip k: the hand ease reads f +- HAND_REACH;
    a seam moves the frames within ``STITCH_FRAMES`` of it (the Stitch), so clip k - 1 joins
    when f is that close to clip k's start (and before it every clip short enough for the
    Stitch to carry an earlier seam into its last frames, ``STITCH_FRAMES + 1`` or fewer),
    clip k + 1 when f is that close to its end."""
    from ..scene.stitch import STITCH_FRAMES
    n = start.shape[0] - 1
    j0 = j1 = k
    if f - HAND_REACH < start[k] or f - start[k] <= STITCH_FRAMES:
        j0 = max(0, min(k - 1, int(np.searchsorted(start, f - HAND_REACH, side="right")) - 1))
        while j0 > 0 and start[j0 + 1] - start[j0] <= STITCH_FRAMES + 1:
            j0 -= 1
    if f + HAND_REACH >= start[k + 1] or start[k + 1] - 1 - f <= STITCH_FRAMES:
        j1 = min(n - 1, max(k, int(np.searchsorted(start, f + HAND_REACH, side="right")) - 1) + 1)
    return j0, j1


def event_ball(features, st, k: int) -> np.ndarray:
    """The ball ``(3,)`` in the hands at clip k's event (a pass's release or catch) as the
    finished plan's ``ball`` row will show it: ``scene.ball.held_ball`` on the clips around
    the event (:func:`event_window`), rounded as the plan writes it, so the sampler's pass
    timing and ``synthesis.check`` on the plan see the same distance. The plan's ball is
    evaluated on the unrounded plan (``build_plan(exact=True)``): then a frame no seam and
    no neighbour's hand reaches holds the clip's own ball placed rigidly
    (``LibraryFeatures.event_ball``); elsewhere the window's held ball is evaluated in the
    frame of its first clip (:func:`window_ball`) and placed rigidly the same way. The held
    ball moves with a rigid motion of the clips it is held on, so both are the plan's row
    to about 1e-14 m, which rounding to the plan's 0.1 mm does not see. Cached on the state
    (states are never changed)."""
    key = ("ball", k)
    if key in st.memo:
        return st.memo[key]
    f = int(st.inst.event_frame[k])
    j0, j1 = event_window(st.inst.start, k, f)
    if j0 == j1 == k:
        local = features.event_ball(int(st.clips[k]))       # f is the clip's event frame
    else:
        local = window_ball(features, st.clips[j0:j1 + 1], st.inst.place[j0:j1 + 1], k - j0)
    x, y, h = st.inst.place[j0]
    c, s = math.cos(h), math.sin(h)
    ball = (x + c * local[0] - s * local[1], y + s * local[0] + c * local[1], local[2])
    out = st.memo[key] = np.array([_r(v) for v in ball])
    return out


WINDOW_KEY_DIGITS = 9     # local placements that agree to 1 nm / 1 nrad share a window ball
WINDOW_CACHE_SIZE = 50_000


def window_ball(features, clips: np.ndarray, place: np.ndarray, k: int) -> np.ndarray:
    """``(3,)``: the held ball at the event of the window's clip ``k`` when the window's
    ``clips`` are played from the placements ``place`` (n, 3), in the frame of its first
    placement. Kept across states on ``features`` (``window_balls``), keyed by the clips
    and their placements relative to the first: a jump that changes a player's earlier
    clips moves the window rigidly and finds it there (about 70 % of the windows a
    three-on-three synthesis evaluates), only a changed window is evaluated again."""
    h0 = float(place[0, 2])
    c, s = math.cos(h0), math.sin(h0)
    d = place[:, :2] - place[0, :2]
    local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1],
                             place[:, 2] - h0])
    key = (tuple(int(v) for v in clips), k,
           tuple(np.round(local, WINDOW_KEY_DIGITS).ravel().tolist()))
    cache = features.window_balls
    out = cache.get(key)
    if out is None:
        from ..scene.ball import held_ball
        from .instantiate import to_world
        lengths = features.length[clips]
        start = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        rows = np.arange(start[-1]) + np.repeat(features.offset[clips] - start[:-1], lengths)
        path = to_world(np.repeat(local, lengths, axis=0), features.path_rows[rows])
        lib_clips = features.library.clips
        entry = {"id": "window", "root_path": root_rows(path, 0, int(start[-1]), exact=True),
                 "clips": [{"clip_id": lib_clips[int(cl)].clip_id,
                            "terminal": lib_clips[int(cl)].terminal,
                            "start_frame": int(start[j]), "end_frame": int(start[j + 1]) - 1,
                            "x": float(local[j, 0]), "y": float(local[j, 1]),
                            "heading_deg": math.degrees(local[j, 2])}
                           for j, cl in enumerate(clips)]}
        f = int(start[k]) + int(features.event[int(clips[k])])
        out = held_ball(features.library, entry, int(start[-1]), [f], features.clip_lookup,
                        features.clip_headings)[0]
        if len(cache) >= WINDOW_CACHE_SIZE:
            cache.clear()
        cache[key] = out
    return out


def build_plan(problem, features, players, *, seed: int, library_ref: str, terms: dict,
               neg_log_p: float, violations: list[dict], feasible: bool, weights: dict,
               tolerances: dict, grammar_name: str,
               frame_count: int | None = None, exact: bool = False) -> dict:
    """The plan of ``players``' scene, ``frame_count`` frames long (default: the longest
    player; clips running past it are cut there), without its ``ball``: the caller
    evaluates the plan once (``scene.evaluate.evaluate_plan``) and writes the ball of that
    evaluation with :func:`set_ball`. ``exact``: placements and root paths unrounded (the
    in-memory twin of the file the ball is evaluated on, :func:`event_ball`)."""
    fps = features.fps
    if frame_count is None:
        frame_count = max([st.inst.num_frames for st in players] + [1])
    lib_clips = features.library.clips
    out_players = []
    events = []
    for spec, st in zip(problem.players, players):
        clips = clip_rows(lib_clips, st, range(st.n), exact=exact)
        root_path = root_rows(st.inst.path, 0, frame_count, exact=exact)
        out_players.append({"id": spec.id, "team": spec.team,
                            "start_symbol": spec.start_symbol,
                            "role_pattern": spec.pattern_text,
                            "action_string": list(st.tokens),
                            "parse_tree": st.tree.to_list(),
                            "clips": clips, "root_path": root_path})
        for a_idx, anchor in enumerate(spec.anchors):
            k = int(st.anchor_tok[a_idx])
            if k < 0 or anchor.kind == "feint":   # plan@1 event types only
                continue
            frame = int(st.inst.event_frame[k])
            at = [_r(st.inst.event_pose[k, 0]), _r(st.inst.event_pose[k, 1])]
            ev = {"player": spec.id, "frame": frame, "at": at, "element": anchor.element,
                  "terminal": st.tokens[k], "clip": k}
            if anchor.kind == "pass":
                ev.update(type="release", **{"from": spec.id, "to": anchor.partner})
            elif anchor.kind == "catch":
                ev.update(type="catch", **{"from": anchor.partner, "to": spec.id})
            elif anchor.kind == "shot":
                ev.update(type="shot")
            elif anchor.kind == "screen":
                ev.update(type="screen", on=anchor.partner)
            elif anchor.kind == "push":
                ev.update(type="push", by=anchor.partner)
            events.append(ev)
    events.sort(key=lambda e: (e["frame"], e["player"]))
    plan = {"format": FORMAT, "diagram": problem.diagram_json, "library": library_ref,
            "grammar": grammar_name, "fps": fps, "frame_count": int(frame_count),
            "seed": int(seed), "ball_holder": problem.ball_holder,
            "neg_log_p": _r(neg_log_p, 4),
            "plausibility": {k: _r(v, 4) for k, v in sorted(terms.items())},
            "feasible": bool(feasible), "violations": violations,
            "tolerances": tolerances, "weights": weights,
            "players": out_players, "events": events}
    return plan


def set_ball(plan: dict, ball: np.ndarray) -> np.ndarray:
    """Write the ball path ``(F, 3)`` into ``plan`` as plan@1 rows (rounded); returns
    the rows as an array, the numbers a reader of the plan file gets."""
    plan["ball"] = [[_r(v) for v in row] for row in ball]
    return np.asarray(plan["ball"], dtype=np.float64)


def write_plan(plan: dict, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(plan, separators=(",", ":")))
    tmp.replace(path)
    return path


def read_plan(path_or_dict) -> dict:
    if isinstance(path_or_dict, dict):
        plan = path_or_dict
        where = "plan"
    else:
        where = str(path_or_dict)
        try:
            plan = json.loads(Path(path_or_dict).read_text())
        except FileNotFoundError:
            raise SynthesisError("plan file not found", where=where,
                                 hint="give the plan written by an earlier 'synthesize'") from None
        except json.JSONDecodeError as exc:
            raise SynthesisError(f"not JSON: {exc.msg}", where=f"{where}:{exc.lineno}",
                                 hint="give a plan@1 file") from None
    if not isinstance(plan, dict) or plan.get("format") != FORMAT:
        raise SynthesisError(f"not a {FORMAT} file", where=where,
                             hint="give the plan written by an earlier 'synthesize'")
    return plan


def init_structures(plan: dict, problem, library, grammar) -> dict[str, tuple[tuple[str, ...], list[int], object]]:
    """Per player id of the earlier plan: (tokens, library clip indices, parse tree) when the
    player still exists with the same team and every clip is in this library."""
    out = {}
    by_id = {p["id"]: p for p in plan.get("players", [])}
    for spec in problem.players:
        p = by_id.get(spec.id)
        if p is None or p.get("team") != spec.team:
            continue
        tokens = tuple(p.get("action_string", []))
        try:
            clips = [library.index_of(str(c.get("clip_id", ""))) for c in p.get("clips", [])]
        except LibraryError:
            log.info("init plan: %s uses clips this library lacks; bootstrapping", spec.id)
            continue
        if len(clips) != len(tokens) or not tokens:
            continue
        tree = grammar.parse(list(tokens), spec.start_symbol)
        if tree is None:
            continue
        out[spec.id] = (tokens, clips, tree)
    return out
