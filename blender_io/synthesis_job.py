"""A synthesis run in a worker thread: no bpy here, so the thread can never touch Blender.

The operator (``operators/synthesis_ops.py``) starts a ``SynthesisJob``, polls ``poll()`` from
the main thread (a modal timer in the UI, a plain loop in background mode), shows the latest
progress and applies ``result`` on the main thread. Cancelling sets F's ``CancelToken``; a
cancelled job reports ``state == "cancelled"`` and its (partial) result is never applied.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any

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


class SynthesisJob:
    """Run F's ``synthesize`` on a thread; states: running, done, failed, cancelled."""

    def __init__(self, inputs: JobInputs) -> None:
        from ..motion_grammar_addon.synthesis import CancelToken
        self.inputs = inputs
        self.cancel_token = CancelToken()
        self.progress = Progress()
        self.state = "idle"
        self.result = None
        self.error: BaseException | None = None
        self._queue: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._started = 0.0

    # ---- worker side (never touches bpy)
    def _on_progress(self, info: dict) -> None:
        self._queue.put(("progress", dict(info)))

    def _run(self) -> None:
        from ..motion_grammar_addon.grammar import load_grammar
        from ..motion_grammar_addon.synthesis import synthesize
        try:
            grammar = self.inputs.grammar
            if isinstance(grammar, str):
                grammar = load_grammar(grammar)
            result = synthesize(self.inputs.diagram, self.inputs.library, grammar,
                                seed=self.inputs.seed, time_limit=self.inputs.time_limit,
                                chains=self.inputs.chains, init=self.inputs.init,
                                progress=self._on_progress, cancel=self.cancel_token)
            self._queue.put(("done", result))
        except BaseException as exc:   # reported on the main thread, never swallowed
            self._queue.put(("failed", exc))

    # ---- main-thread side
    def start(self) -> "SynthesisJob":
        self.state = "running"
        self._started = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="motion-grammar-synthesis",
                                        daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        self.cancel_token.cancel()

    def poll(self, timeout: float = 0.0) -> str:
        """Drain worker messages; returns the state. ``timeout`` waits for the first one."""
        self.progress.elapsed = time.perf_counter() - self._started
        block = timeout > 0
        while True:
            try:
                kind, payload = self._queue.get(block=block, timeout=timeout if block else None)
            except queue.Empty:
                break
            block = False
            if kind == "progress":
                self.progress.iteration = int(payload.get(
                    "iterations", payload.get("iteration", self.progress.iteration)))
                best = payload.get("best_neg_log_p", payload.get("neg_log_p"))
                if best is not None:
                    self.progress.best_neg_log_p = float(best)
                self.progress.extra = payload
            elif kind == "done":
                self.result = payload
                self.state = "cancelled" if self.cancel_token.cancelled else "done"
            elif kind == "failed":
                self.error = payload
                self.state = "failed"
        return self.state

    def wait(self, poll_interval: float = 0.1) -> str:
        """Block until the worker ends (background mode); returns the final state."""
        while self.poll(timeout=poll_interval) == "running":
            pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        return self.state

    @property
    def finished(self) -> bool:
        return self.state in ("done", "failed", "cancelled")
