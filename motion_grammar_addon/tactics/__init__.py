"""Tactics board: the diagram model, its validation and what a play implies (thesis 3.3).

Never imports bpy. Typical use::

    diagram = load_diagram("play.json")          # or a dict; DiagramError(problems=[...])
    a = analyse(diagram, "basketball")            # DiagramError when infeasible

What ``analyse`` returns (:class:`DiagramAnalysis`), for the synthesiser:

- ``a.ball_holder``: who has the ball at the start (None: no pass or shot drawn).
- ``a.order``: element indices in a time order; ``a.precedence``: ``(before, after)`` pairs,
  ``a.reasons[(before, after)]`` says why; ``a.sequences[player]``: that player's elements in
  time order (a pass is on both players' timelines, a screen also on the defender's).
- ``a.roles[player]`` (:class:`PlayerRole`): ``start``, ``facing`` (rad), ``opponent``,
  ``segments``; each :class:`Segment` has ``element`` (None for the implied initial
  ``hold`` and a defender's ``guard``), ``kind`` (hold, move, dribble, pass, catch, shoot,
  layup, screen, push, feint, pivot, guard), ``tokens`` / ``terminals`` (the role-pattern
  elements it contributes), ``start``/``end`` (m), ``path`` (polyline to follow),
  ``events`` (release, catch, shot, screen, push, feint), ``holding`` (ball) and ``partner``.
- ``a.patterns[player]``: the grammar's ``RolePattern`` (concatenated segment tokens);
  ``a.pattern_text`` the same as text; ``a.starts[player]`` the start symbol.
- ``a.constraints``: :class:`Constraint` (kind pos | path | dir | dist | line | synch), each
  tied to ``player``, ``element``, ``segment`` (index into ``roles[player].segments``) and an
  ``event``; cross-player ``synch`` constraints (``a.synchs``) come last, with
  ``partner``/``partner_segment``/``partner_event`` and ``offset`` in seconds.
- Feasible means more than eq. 3.8: ball, screen and push terminals may appear only where the
  pattern has them (see ``grammar_check``).

``diagram_changes(old, new)`` says which players changed structurally or only in geometry,
for incremental updates. ``court`` holds the FIBA half-court geometry shared with the Blender court builder.
"""

from . import court
from .analysis import DiagramAnalysis, analyse
from .constraints import PASS_SPEED, Constraint
from .diff import DiagramChanges, diagram_changes
from .grammar_check import EXCLUSIVE_TERMINALS
from .model import FORMAT, Diagram, Element, Player
from .roles import PatternToken, PlayerRole, Segment
from .validate import diagram_from_dict, load_diagram

__all__ = ["EXCLUSIVE_TERMINALS", "FORMAT", "PASS_SPEED", "Constraint", "Diagram",
           "DiagramAnalysis", "DiagramChanges", "Element", "diagram_changes", "PatternToken", "Player", "PlayerRole", "Segment",
           "analyse", "court", "diagram_from_dict", "load_diagram"]
