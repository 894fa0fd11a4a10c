"""A synthesis run in a worker thread (``blender_io.jobs.Job``): no bpy here, so the thread
can never touch Blender.

The operator (``operators/synthesis_ops.py``) starts a ``SynthesisJob``, polls ``poll()`` from
the main thread (a modal timer in the UI, a plain loop in background mode), shows the latest
progress and applies ``result`` on the main thread. Cancelling sets F's ``CancelToken``; a
cancelled job reports ``state == "cancelled"`` and its (partial) result is never applied.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from .jobs import Job

log = logging.getLogger(__name__)


@dataclass
class JobInputs:
    """Everything the worker needs, as engine objects (no Blender data)."""

    diagram: Any                 # tactics.Diagram (or a diagram@1 dict)
    library: Any                 # library.ActionLibrary
    grammar: Any = "basketball"  # grammar.Grammar or a shipped name / path
    seed: int = 0
    time_limit: float = 10.0
    chains: int = 4
    init: dict | None = None     # last plan, for an incremental Update


@dataclass
class Progress:
    iteration: int = 0
    best_neg_log_p: float | None = None
    elapsed: float = 0.0
    extra: dict = field(default_factory=dict)


class SynthesisJob(Job):
    """Run F's ``synthesize`` on a thread (``blender_io.jobs.Job``): running, done, failed,
    cancelled."""

    thread_name = "motion-grammar-synthesis"

    def __init__(self, inputs: JobInputs) -> None:
        from ..motion_grammar_addon.synthesis import CancelToken
        super().__init__(inputs, Progress(), CancelToken())

    # ---- worker side (never touches bpy)
    def _on_progress(self, info: dict) -> None:
        super()._on_progress(dict(info))

    def run(self):
        from ..motion_grammar_addon.grammar import load_grammar
        from ..motion_grammar_addon.synthesis import synthesize
        grammar = self.inputs.grammar
        if isinstance(grammar, str):
            grammar = load_grammar(grammar)
        return synthesize(self.inputs.diagram, self.inputs.library, grammar,
                          seed=self.inputs.seed, time_limit=self.inputs.time_limit,
                          chains=self.inputs.chains, init=self.inputs.init,
                          progress=self._on_progress, cancel=self.cancel_token)

    # ---- main-thread side
    def _fold_progress(self, payload: dict) -> None:
        self.progress.iteration = int(payload.get(
            "iterations", payload.get("iteration", self.progress.iteration)))
        best = payload.get("best_neg_log_p", payload.get("neg_log_p"))
        if best is not None:
            self.progress.best_neg_log_p = float(best)
        self.progress.extra = payload
