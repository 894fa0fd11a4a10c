"""Flamenco: the ``motion-grammar-batch`` job type compiled under node with this project's
TEST-ONLY stand-in of Flamenco's job compiler API (flamenco_author_standin.js), and the
submitter against a loopback HTTP stub of the manager's job endpoints (written here from
Flamenco's OpenAPI: GET /api/v3/jobs/type/{name}, POST /api/v3/jobs, POST /api/v3/jobs/check).
Flamenco's binaries are not reachable from this machine."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from motion_grammar_addon.cli import main
from motion_grammar_addon.farm import BatchSpec, Launcher, build_tasks
from motion_grammar_addon.farm.flamenco import JOB_TYPE, job_settings, write_job_type

from farm_support import STANDIN_JS, fake_diagram

NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(NODE is None, reason="node is not installed (make setup)")
VARIABLES = {"blender": "/opt/blender/blender", "blenderArgs": "-b"}
BLENDER = Launcher("/opt/blender/blender", "blender")


def compile_job(job_type: Path, settings: dict, tmp_path: Path) -> subprocess.CompletedProcess:
    job = tmp_path / "job.json"
    job.write_text(json.dumps({"name": "test", "type": JOB_TYPE, "settings": settings,
                               "variables": VARIABLES}))
    return subprocess.run([NODE, str(STANDIN_JS), str(job_type), str(job)],
                          capture_output=True, text=True, timeout=60)


@pytest.fixture
def job_type(tmp_path) -> Path:
    return write_job_type(tmp_path / "scripts", script="/ext/batch_render.py")


def batch(tmp_path, **fields) -> BatchSpec:
    base = dict(diagrams=(fake_diagram(tmp_path, "screen"), fake_diagram(tmp_path, "weave")),
                seeds=(0, 1, 2, 5), out="/farm/out", library="/farm/lib/snu.mglib",
                script="/ext/batch_render.py", time_limit=7.5, chains=2)
    return BatchSpec(**{**base, **fields})


@pytest.mark.parametrize("fields", [
    {},
    {"engines": ("workbench", "cycles"), "resolutions": ("640x360", "1280x720"),
     "samples": (8,), "video": False, "allow_infeasible": True},
    {"blend": "/farm/court.blend", "still": False, "time_limit": None, "chains": None,
     "library": None},
    {"rigs": ("/farm/chars/hero.blend:HeroRig", "defense=/farm/chars/ue.fbx"),
     "rig_map": "/farm/chars/map.json", "exports": ("glb", "fbx"), "keep_nla": True},
])
def test_job_type_tasks_equal_the_python_builder(tmp_path, job_type, fields):
    spec = batch(tmp_path, **fields)
    done = compile_job(job_type, job_settings(spec), tmp_path)
    assert done.returncode == 0, done.stderr
    compiled = json.loads(done.stdout)
    assert compiled["job_type"]["name"] == JOB_TYPE
    assert {s["key"] for s in compiled["job_type"]["settings"]} == set(job_settings(spec))
    tasks = build_tasks(spec)
    assert [t["name"] for t in compiled["tasks"]] == [t.name for t in tasks]
    for js, py in zip(compiled["tasks"], tasks):
        assert js["type"] == "blender"
        assert [c["name"] for c in js["commands"]] == ["blender-render"]
        assert js["commands"][0]["parameters"] == py.flamenco_command()
        assert js["argv"] == py.argv(BLENDER)          # what the worker runs
    outs = [t["argv"][t["argv"].index("--out") + 1] for t in compiled["tasks"]]
    assert len(set(outs)) == len(outs) == len({t["name"] for t in compiled["tasks"]})


def test_an_empty_diagram_list_throws(tmp_path, job_type):
    settings = job_settings(batch(tmp_path)) | {"diagrams": " ; "}
    done = compile_job(job_type, settings, tmp_path)
    assert done.returncode == 1 and "no diagram given" in done.stderr


def test_bad_settings_throw_with_the_reason(tmp_path, job_type):
    base = job_settings(batch(tmp_path))
    for change, reason in (({"seeds": "4-1"}, "runs backwards"),
                           ({"engines": "povray"}, "unknown engine"),
                           ({"diagrams": "/a/screen.json;/b/screen.json"}, "both named")):
        done = compile_job(job_type, base | change, tmp_path)
        assert done.returncode == 1 and reason in done.stderr, (change, done.stderr)


def _code_only(source: str) -> str:
    source = re.sub(r"/\*.*?\*/", "", source, flags=re.DOTALL)
    return re.sub(r"//[^\n]*", "", source)


def test_job_type_uses_only_flamenco_globals(job_type):
    code = _code_only(job_type.read_text())
    for name in ("console", "require", "setTimeout", "setInterval", "setImmediate",
                 "process", "module.exports"):
        assert not re.search(rf"\b{re.escape(name)}\b", code), name
    # Every addCommand / addDependency comes before the task's addTask (Flamenco copies it).
    assert code.index("task.addCommand(") < code.index("job.addTask(task)")


def test_the_standin_enforces_strict_mode_and_add_order(tmp_path):
    """The stand-in rejects what Flamenco would reject or silently lose, so a job type that
    passes it is not passing by accident."""
    cases = {
        "late_command.js": 'const JOB_TYPE = {label: "x", settings: []};\n'
                           'function compileJob(job) { const t = author.Task("a", "misc");\n'
                           '  job.addTask(t); t.addCommand(author.Command("echo", {})); }\n',
        "sloppy.js": 'const JOB_TYPE = {label: "x", settings: []};\n'
                     'function compileJob(job) { undeclared = 1; }\n',
        "logs.js": 'const JOB_TYPE = {label: "x", settings: []};\n'
                   'function compileJob(job) { console.log("hi"); }\n',
    }
    for name, source in cases.items():
        path = tmp_path / name
        path.write_text(source)
        done = compile_job(path, {}, tmp_path)
        assert done.returncode == 1, name
    assert "after job.addTask" in compile_job(tmp_path / "late_command.js", {}, tmp_path).stderr


# ------------------------------------------------------------------ the submitter


class StubManager:
    """A loopback stand-in of the manager's job endpoints (as Flamenco's api_impl/jobs.go
    answers them): the job type written by the extension with an etag, 404 "no such job type
    known", submitted jobs compiled with the node stand-in (400 with the compile error), 412
    for a stale etag, 204 for a good check and 200 with the stored job."""

    def __init__(self, job_type: Path, tmp_path: Path):
        self.job_type_file, self.tmp = job_type, tmp_path
        self.etag = "etag-1"
        self.requests: list[tuple[str, str, dict | None]] = []
        self.jobs: list[dict] = []
        self.compiled: list[dict] = []
        self.has_type = True
        self.after_get = None
        stub = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def answer(self, status, body=None):
                data = b"" if body is None else json.dumps(body).encode()
                self.send_response(status)
                if data:
                    self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):
                stub.requests.append(("GET", self.path, None))
                if self.path == f"/api/v3/jobs/type/{JOB_TYPE}" and stub.has_type:
                    info = stub.job_type_info() | {"etag": stub.etag}
                    if stub.after_get is not None:
                        stub.after_get()
                    return self.answer(200, info)
                return self.answer(404, {"code": 404, "message": "no such job type known"})

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                stub.requests.append(("POST", self.path, body))
                if self.path not in ("/api/v3/jobs", "/api/v3/jobs/check"):
                    return self.answer(404, {"code": 404, "message": "no such endpoint"})
                if body.get("type_etag") and body["type_etag"] != stub.etag:
                    return self.answer(412, {"code": 412, "message": "rejecting job because its "
                                             "settings are outdated, refresh the job type"})
                done = compile_job(stub.job_type_file, body["settings"], stub.tmp)
                if done.returncode != 0:
                    return self.answer(400, {"code": 400, "message": done.stderr.strip()})
                if self.path.endswith("/check"):
                    return self.answer(204)
                stub.compiled.append(json.loads(done.stdout))
                job = body | {"id": f"job-{len(stub.jobs) + 1}", "status": "queued"}
                stub.jobs.append(job)
                return self.answer(200, job)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def job_type_info(self) -> dict:
        empty = {"diagrams": "x.json", "seeds": "0", "output_root": "/o"}
        done = compile_job(self.job_type_file, empty, self.tmp)
        return json.loads(done.stdout)["job_type"]

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def submit_args(tmp_path, url, *more):
    diagrams = [fake_diagram(tmp_path, "screen"), fake_diagram(tmp_path, "weave")]
    return ["farm", "flamenco-submit", "--manager", url, "--diagram", *diagrams,
            "--seeds", "0-3", "--out", str(tmp_path / "shared" / "out"),
            "--script", "/ext/batch_render.py", "--time-limit", "5", *more]


def test_check_sends_the_type_etag_and_stores_nothing(tmp_path, job_type, capsys):
    with StubManager(job_type, tmp_path) as stub:
        assert main(submit_args(tmp_path, stub.url, "--check")) == 0
    assert "the manager compiles" in capsys.readouterr().out
    (get, _, _), (post, path, body) = stub.requests
    assert (get, post, path) == ("GET", "POST", "/api/v3/jobs/check")
    assert body["type"] == JOB_TYPE and body["type_etag"] == "etag-1"
    assert body["settings"]["seeds"] == "0-3" and body["submitter_platform"]
    assert stub.jobs == []


def test_submit_queues_the_builders_tasks(tmp_path, job_type, capsys):
    with StubManager(job_type, tmp_path) as stub:
        assert main(submit_args(tmp_path, stub.url, "--name", "playbook")) == 0
    assert "submitted 'playbook' as job job-1 (8 tasks)" in capsys.readouterr().out
    body = stub.requests[-1][2]
    assert body["name"] == "playbook" and body["priority"] == 50
    spec = BatchSpec(diagrams=tuple(body["settings"]["diagrams"].split(";")),
                     seeds=(0, 1, 2, 3), out=str(tmp_path / "shared" / "out"),
                     script="/ext/batch_render.py", time_limit=5)
    expected = [t.argv(BLENDER) for t in build_tasks(spec)]
    assert [t["argv"] for t in stub.compiled[0]["tasks"]] == expected


def test_a_stale_etag_tells_the_user_to_refresh_job_types(tmp_path, job_type, capsys):
    with StubManager(job_type, tmp_path) as stub:
        def changed():                # the job type file changes right after it was read
            stub.etag = "etag-2"
        stub.after_get = changed
        assert main(submit_args(tmp_path, stub.url)) == 1
    err = capsys.readouterr().err
    assert "stale job type etag" in err and "refresh the job types" in err
    assert stub.jobs == []


def test_missing_job_type_and_compile_errors_are_explained(tmp_path, job_type, capsys):
    with StubManager(job_type, tmp_path) as stub:
        stub.has_type = False
        assert main(submit_args(tmp_path, stub.url)) == 1
        assert "has no job type 'motion-grammar-batch'" in capsys.readouterr().err
        stub.has_type = True
        bad = submit_args(tmp_path, stub.url)
        bad[bad.index("--seeds") + 1] = "0-3"
        bad += ["--engine", "cycles", "workbench"]
        (tmp_path / "scripts" / "motion_grammar_batch.js").write_text(
            job_type.read_text().replace('const ENGINES = ["workbench", "eevee", "cycles"];',
                                         'const ENGINES = ["workbench"];'))
        assert main(bad) == 1
        err = capsys.readouterr().err
        assert "refused the job (HTTP 400)" in err and "unknown engine 'cycles'" in err


def test_unreachable_manager(tmp_path, capsys):
    assert main(submit_args(tmp_path, "http://127.0.0.1:9", "--check")) == 1
    assert "cannot reach the Flamenco manager" in capsys.readouterr().err
