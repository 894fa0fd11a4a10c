"""Flamenco 3: write the ``motion-grammar-batch`` job type and submit batches to a manager.

The job type is the JavaScript file ``motion_grammar_batch.js`` (Flamenco names a job type
after its file, ``_`` read as ``-``), written from the template beside this module with this
machine's defaults filled in. Submission follows the manager's REST API (standard library
HTTP only): ``GET /api/v3/jobs/type/{name}`` gives the job type and its ``etag``;
``POST /api/v3/jobs/check`` compiles a ``SubmittedJob`` without storing it (204), and
``POST /api/v3/jobs`` submits it (200 with the job); a ``type_etag`` the manager no longer
has answers 412.
"""

from __future__ import annotations

import json
import logging
import platform
import re
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from ..errors import FarmError
from .tasks import BatchSpec, format_seeds

log = logging.getLogger(__name__)

JOB_TYPE = "motion-grammar-batch"
JOB_TYPE_FILE = "motion_grammar_batch.js"
TEMPLATE = Path(__file__).with_name(JOB_TYPE_FILE)
_DEFAULTS = re.compile(r"/\* defaults: \*/.*?/\* :defaults \*/", re.DOTALL)
LIST_SEPARATOR = ";"
REFRESH_HINT = ("refresh the job types (Blender: the Flamenco add-on's refresh button; web "
                "interface: reload) and submit again")


def job_type_source(script: str, library: str = "", output_root: str = "") -> str:
    """The job type file's text with these defaults (paths as the workers see them)."""
    defaults = json.dumps({"script": script, "library": library, "output_root": output_root})
    text = TEMPLATE.read_text(encoding="utf-8")
    return _DEFAULTS.sub(lambda _: f"/* defaults: */ {defaults} /* :defaults */", text, count=1)


def write_job_type(target: Path, **defaults) -> Path:
    """Write the job type into ``target`` (a folder, e.g. the manager's ``scripts/``, or a
    file path ending in ``motion_grammar_batch.js``)."""
    target = Path(target)
    if target.suffix != ".js":
        target = target / JOB_TYPE_FILE
    elif target.name != JOB_TYPE_FILE:
        raise FarmError(f"Flamenco names a job type after its file: {target.name} would be "
                        f"job type {target.stem.replace('_', '-')!r}", where=str(target),
                        hint=f"name the file {JOB_TYPE_FILE}")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(job_type_source(**defaults), encoding="utf-8")
    return target


def job_settings(spec: BatchSpec) -> dict:
    """The ``settings`` of a SubmittedJob for ``spec``; the job type builds the same tasks
    from them as :func:`tasks.build_tasks` builds from ``spec``."""
    if spec.extra_args:
        raise FarmError("extra batch_render.py flags (after --) are not part of the Flamenco "
                        "job type", where="flamenco-submit",
                        hint="drop them, or run the batch with `farm run`")

    def joined(values) -> str:
        return LIST_SEPARATOR.join(str(v) for v in values if v is not None)

    for d in spec.diagrams + spec.rigs:
        if LIST_SEPARATOR in d:
            raise FarmError(f"a diagram path contains {LIST_SEPARATOR!r}, the list separator",
                            where=d, hint="rename the file or folder")
    return {"diagrams": joined(spec.diagrams),
            "seeds": format_seeds(spec.seeds),
            "library": spec.library or "", "output_root": spec.out,
            "engines": joined(spec.engines), "resolutions": joined(spec.resolutions),
            "samples": joined(spec.samples),
            "time_limit": float(spec.time_limit or 0.0),
            "chains": int(spec.chains or 0), "still": bool(spec.still),
            "video": bool(spec.video), "allow_infeasible": bool(spec.allow_infeasible),
            "rigs": joined(spec.rigs), "rig_map": spec.rig_map or "",
            "exports": joined(spec.exports), "keep_nla": bool(spec.keep_nla),
            "script": spec.script, "blendfile": spec.blend or ""}


def submitted_job(spec: BatchSpec, name: str, type_etag: str, priority: int = 50) -> dict:
    """A ``SubmittedJob`` (Flamenco's OpenAPI schema) for ``spec``."""
    return {"name": name, "type": JOB_TYPE, "type_etag": type_etag, "priority": int(priority),
            "submitter_platform": platform.system().lower() or "linux",
            "settings": job_settings(spec),
            "metadata": {"motion_grammar.diagrams": str(len(spec.diagrams)),
                         "motion_grammar.seeds": str(len(spec.seeds))}}


@dataclass
class Answer:
    status: int
    body: dict | None


class Manager:
    """The few Flamenco manager calls the submitter needs (standard library HTTP)."""

    def __init__(self, url: str, timeout: float = 30.0) -> None:
        if not re.match(r"^https?://", url):
            raise FarmError(f"manager URL {url!r} must start with http:// or https://",
                            where="--manager", hint="e.g. --manager http://flamenco:8080")
        self.url = url.rstrip("/")
        self.timeout = timeout

    def _call(self, method: str, path: str, body: dict | None = None) -> Answer:
        data = None if body is None else json.dumps(body).encode("utf-8")
        request = urllib.request.Request(
            self.url + path, data=data, method=method,
            headers={"Accept": "application/json",
                     **({"Content-Type": "application/json"} if data is not None else {})})
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                raw = response.read()
                return Answer(response.status, json.loads(raw) if raw.strip() else None)
        except urllib.error.HTTPError as exc:
            raw = exc.read()
            try:
                parsed = json.loads(raw) if raw.strip() else None
            except ValueError:
                parsed = {"message": raw.decode("utf-8", "replace")[:500]}
            return Answer(exc.code, parsed)
        except (urllib.error.URLError, OSError) as exc:
            reason = getattr(exc, "reason", exc)
            raise FarmError(f"cannot reach the Flamenco manager: {reason}",
                            where=self.url + path,
                            hint="check --manager (the URL of its web interface)") from exc

    def job_type(self, name: str = JOB_TYPE) -> dict:
        answer = self._call("GET", f"/api/v3/jobs/type/{name}")
        if answer.status != 200 or not isinstance(answer.body, dict) or "etag" not in answer.body:
            raise FarmError(
                f"the manager has no job type {name!r} (HTTP {answer.status}: "
                f"{_message(answer)})", where=self.url,
                hint=f"write it with `farm flamenco-jobtype --out MANAGER_DIR/scripts/` next "
                     f"to flamenco-manager, then {REFRESH_HINT}")
        return answer.body

    def check(self, job: dict) -> Answer:
        return self._call("POST", "/api/v3/jobs/check", job)

    def submit(self, job: dict) -> Answer:
        return self._call("POST", "/api/v3/jobs", job)


def _message(answer: Answer) -> str:
    body = answer.body if isinstance(answer.body, dict) else {}
    return str(body.get("message") or body or "no message")


def submit_batch(spec: BatchSpec, manager: Manager, *, name: str, check_only: bool = False,
                 priority: int = 50) -> dict:
    """Check or submit ``spec`` as one job; returns the manager's job (``{}`` for a check).
    Raises :class:`FarmError` naming the cause: no such job type, a job type older than this
    extension, a stale etag (refresh job types) or the compile error the manager reports."""
    job_type = manager.job_type()
    ours = set(job_settings(spec))
    theirs = {s.get("key") for s in job_type.get("settings", []) if isinstance(s, dict)}
    if ours - theirs:
        raise FarmError(
            f"the manager's {JOB_TYPE} job type has no setting "
            f"{', '.join(sorted(ours - theirs))}: it is older than this extension",
            where=manager.url,
            hint=f"write it again with `farm flamenco-jobtype --out MANAGER_DIR/scripts/`, "
                 f"then {REFRESH_HINT}")
    job = submitted_job(spec, name, job_type["etag"], priority)
    answer = manager.check(job) if check_only else manager.submit(job)
    if answer.status == 412:
        raise FarmError(f"the manager's {JOB_TYPE} job type changed since it was read "
                        f"(stale job type etag {job['type_etag']}: {_message(answer)})",
                        where=manager.url, hint=REFRESH_HINT)
    if check_only and answer.status == 204:
        return {}
    if not check_only and answer.status == 200 and isinstance(answer.body, dict):
        return answer.body
    raise FarmError(f"the manager refused the job (HTTP {answer.status}): {_message(answer)}",
                    where=manager.url, hint="fix the batch settings named in the message")
