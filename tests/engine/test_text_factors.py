"""Chapter 5's f_local and f_global on real plans of scripts."""

from __future__ import annotations

import numpy as np
import pytest

from motion_grammar_addon.text.animate import animate_script
from motion_grammar_addon.text.factors import (global_alignment, local_alignment,
                                               minimum_spanning_tree)


pytestmark = pytest.mark.usefixtures("vector_cache")


def test_minimum_spanning_tree_of_a_line_and_a_square():
    line = np.array([[0.0, 0], [3, 0], [1, 0], [2, 0]])
    assert sorted(tuple(sorted(e)) for e in minimum_spanning_tree(line)) == \
        [(0, 2), (1, 3), (2, 3)]
    square = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]])
    edges = minimum_spanning_tree(square)
    assert len(edges) == 4 and all(4 in e for e in edges)     # the centre joins all corners


def test_global_alignment_is_small_when_the_places_are_reached(sample_library, library_mapper):
    scene = {"door": (3.0, 8.5), "table": (-3.0, 4.0)}
    result = animate_script("Alice walks to the door, then she runs to the table.",
                            sample_library, mapper=library_mapper, scene=scene, seed=0,
                            time_limit=6.0)
    eta, edges = global_alignment(result.plan, result.staging)
    assert len(edges) == 1 and {edges[0][0], edges[0][1]} == {"Alice walk", "Alice run"}
    path = np.asarray(result.plan["players"][0]["root_path"])
    reached = [np.linalg.norm(path[:, :2] - np.asarray(p), axis=1).min() for p in scene.values()]
    assert eta == pytest.approx(edges[0][2])
    assert eta <= 0.5 * (sum(reached) + 0.1)        # w_v |v - v'| bounded by the two misses
    text = result.plan["text"]
    assert text["f_global"] == pytest.approx(eta, abs=1e-6) and "f_local" in text


def test_local_alignment_pairs_consecutive_interactions(sample_library, library_mapper):
    result = animate_script("A1 passes the ball to A2. A2 passes the ball back to A1.",
                            sample_library, mapper=library_mapper, seed=0, time_limit=6.0)
    delta, pairs = local_alignment(result.plan, 30.0)
    assert [(a, b) for a, b, _ in pairs] == [("pass A1->A2", "pass A2->A1")]
    assert delta == pytest.approx(pairs[0][2]) and delta >= 0
    single = animate_script("A1 passes the ball to A2.", sample_library,
                            mapper=library_mapper, seed=0, time_limit=4.0)
    assert local_alignment(single.plan, 30.0) == (0.0, [])


@pytest.mark.parametrize("verb,gait", [("walks", "walk"), ("runs", "run")])
def test_the_verb_decides_how_the_character_moves(sample_library, library_mapper, verb, gait):
    result = animate_script(f"Alice {verb} to the door.", sample_library, mapper=library_mapper,
                            scene={"door": (3.0, 4.0), "Alice": (-2.0, 6.0)}, seed=1,
                            time_limit=6.0)
    tokens = result.plan["players"][0]["action_string"]
    moving = [t for t in tokens if t in {"walk", "run"}]
    assert result.feasible and moving
    assert sum(t == gait for t in moving) >= 2 * len(moving) / 3, tokens
