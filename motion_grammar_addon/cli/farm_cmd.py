"""``farm run | flamenco-jobtype | flamenco-submit | openjd-template``: batches of plays and
variants (diagrams x seeds x engines x resolutions x samples) on a render farm.

``farm run`` prints one row per task as it finishes (play, seed, status, feasible,
violations, seconds, output) with progress on stderr, then every permanent failure with its
exit code and the end of its log, and writes ``OUT/contact_sheet.png`` (one frame per
variant). Exit 0 when every task succeeded, 1 when any failed (the others still ran), any was
infeasible (unless ``--allow-infeasible``) or the batch is wrong, 2 for a bad command line.
See docs/farm.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)

ROW = ("{play:<20} {seed:>5}  {variant:<18} {status:<10} {feasible:<8} {violations:>10} "
       "{seconds:>8}  {out}")


def _batch_arguments(p: argparse.ArgumentParser, *, out_help: str) -> None:
    p.add_argument("--diagram", nargs="+", required=True, metavar="D",
                   help="diagram@1 JSON files (paths as the workers see them)")
    p.add_argument("--seeds", default="0", metavar="RANGE",
                   help="sampler seeds: 0-7, 1,3,5-9 (Flamenco frame-range notation; default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help=out_help)
    p.add_argument("--library", default=None, metavar="LIB",
                   help="action library .mglib (default: the shipped one)")
    p.add_argument("--engine", nargs="+", default=[None], metavar="E",
                   help="render engine(s): workbench, eevee, cycles; several make variants")
    p.add_argument("--resolution", nargs="+", default=[None], metavar="WxH",
                   help="render size(s), e.g. 640x360 1280x720; several make variants")
    p.add_argument("--samples", nargs="+", type=int, default=[None], metavar="N",
                   help="render samples; several make variants")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="synthesis time limit per task (default: batch_render.py's)")
    p.add_argument("--chains", type=int, default=None, metavar="K",
                   help="tempering chains per task (default: batch_render.py's)")
    p.add_argument("--blend", default=None, metavar="FILE",
                   help="a .blend every task starts from (court, scene)")
    p.add_argument("--script", default=None, metavar="PATH",
                   help="batch_render.py as the workers see it (default: this extension's)")
    p.add_argument("--no-still", action="store_true",
                   help="do not render the middle frame (no contact sheet)")
    p.add_argument("--no-video", action="store_true", help="do not render the MP4s")
    p.add_argument("--allow-infeasible", action="store_true",
                   help="pass --allow-infeasible to every task: a play without a violation-"
                        "free scene in the time limit exits 0 (it is rendered either way); "
                        "farm run then exits 0 for infeasible tasks too")
    p.add_argument("--rig", action="append", default=[], metavar="[ID=]FILE[:OBJECT]",
                   help="pass --rig to every task: every player (or player/team ID) on the "
                        "armature of a .blend/.fbx/.glb file (repeatable)")
    p.add_argument("--rig-map", default=None, metavar="MAP.json",
                   help="pass --rig-map: a JSON bone map for the characters")
    p.add_argument("--export", action="append", default=[], choices=("glb", "fbx"),
                   help="pass --export: also write NAME.glb / NAME.fbx per task (repeatable)")
    p.add_argument("--keep-nla", action="store_true",
                   help="pass --keep-nla: the characters' keys as NLA strips")


def register(subparsers) -> None:
    farm = subparsers.add_parser("farm", help="batches of plays and variants on a render farm")
    sub = farm.add_subparsers(dest="farm_command", metavar="SUBCOMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run a batch here or on a Dask cluster")
    _batch_arguments(p, out_help="output folder; task outputs go to OUT/<play>/seed-<n>")
    p.add_argument("--backend", choices=("local", "dask"), default="dask",
                   help="dask (default: a LocalCluster of --workers processes, or --scheduler) "
                        "or local (one task after another in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://farm-head:8786")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="LocalCluster worker processes, one task each (default 2)")
    p.add_argument("--retries", type=int, default=1, metavar="K",
                   help="run a failed or timed-out task up to K more times (default 1)")
    p.add_argument("--task-timeout", type=float, default=None, metavar="S",
                   help="kill a task (its whole process group) after S seconds")
    p.add_argument("--skip-existing", action="store_true",
                   help="skip tasks a previous run completed (resume)")
    p.add_argument("--blender", default=None, metavar="PATH",
                   help="a Blender binary, or a Python with bpy (named python*); default: "
                        "blender on PATH, else this Python if it has bpy")
    p.add_argument("--no-contact-sheet", action="store_true",
                   help="do not write OUT/contact_sheet.png")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document with every task's result instead of rows")
    p.add_argument("extra", nargs="*", metavar="-- FLAG",
                   help="after --: more batch_render.py flags for every task")
    p.set_defaults(handler=run_cmd)

    p = sub.add_parser("flamenco-jobtype", help="write the Flamenco job type file")
    p.add_argument("--out", default=".", metavar="PATH",
                   help="folder (e.g. the manager's scripts/) or motion_grammar_batch.js path")
    p.add_argument("--script", default=None, metavar="PATH",
                   help="default batch_render.py path on the workers")
    p.add_argument("--library", default="", metavar="LIB", help="default action library")
    p.add_argument("--output-root", default="", metavar="DIR", help="default output folder")
    p.set_defaults(handler=jobtype_cmd)

    p = sub.add_parser("flamenco-submit", help="submit a batch to a Flamenco manager")
    _batch_arguments(p, out_help="output folder on the shared storage (OUT/<play>/seed-<n>)")
    p.add_argument("--manager", required=True, metavar="URL",
                   help="the manager, e.g. http://flamenco-manager:8080")
    p.add_argument("--check", action="store_true",
                   help="only let the manager compile the job (nothing is stored)")
    p.add_argument("--name", default=None, help="job name (default: from the diagrams)")
    p.add_argument("--priority", type=int, default=50)
    p.set_defaults(handler=submit_cmd)

    p = sub.add_parser("openjd-template", help="write an Open Job Description job template")
    _batch_arguments(p, out_help="output folder of the batch (OUT/<play>/seed-<n>)")
    p.add_argument("--template", default="motion_grammar_batch.openjd.yaml", metavar="FILE",
                   help="template file to write (.yaml or .json)")
    p.add_argument("--blender", default=None, metavar="PATH",
                   help="default Blender binary, or Python with bpy, on the workers")
    p.add_argument("--task-timeout", type=float, default=None, metavar="S",
                   help="the action's timeout")
    p.set_defaults(handler=openjd_cmd)


def _spec(args: argparse.Namespace, extra: list[str] | None = None):
    from ..farm.execute import ALLOW_INFEASIBLE
    from ..farm.tasks import DEFAULT_SCRIPT, BatchSpec, parse_seeds
    allow = args.allow_infeasible or ALLOW_INFEASIBLE in (extra or ())
    extra = [a for a in extra or () if a != ALLOW_INFEASIBLE]
    return BatchSpec(diagrams=tuple(args.diagram), seeds=parse_seeds(args.seeds), out=args.out,
                     library=args.library, engines=tuple(args.engine),
                     resolutions=tuple(args.resolution), samples=tuple(args.samples),
                     time_limit=args.time_limit, chains=args.chains, blend=args.blend,
                     still=not args.no_still, video=not args.no_video,
                     allow_infeasible=allow, rigs=tuple(dict.fromkeys(args.rig)), rig_map=args.rig_map,
                     exports=tuple(dict.fromkeys(args.export)), keep_nla=args.keep_nla,
                     script=args.script or str(DEFAULT_SCRIPT),
                     extra_args=tuple(extra or ())).resolved()


def _row(result) -> str:
    feasible = "-" if result.feasible is None else ("yes" if result.feasible else "no")
    return ROW.format(play=result.play, seed=result.seed, variant=result.variant or "-",
                      status=result.status, feasible=feasible,
                      violations="-" if result.violations is None else result.violations,
                      seconds=f"{result.seconds:.1f}", out=result.out)


def failure_report(result) -> str:
    """What a permanent failure says: play, seed, exit code, attempts, the log's end."""
    detail = "" if result.message.startswith("exit code") else f" ({result.message})"
    lines = [f"FAILED {result.play} seed {result.seed}"
             + (f" [{result.variant}]" if result.variant else "")
             + f": exit code {result.exit_code}{detail} after {result.attempts} attempt(s); "
               f"log {result.log_path}"]
    lines += [f"  | {line}" for line in result.log_tail]
    return "\n".join(lines)


def _quiet_dask() -> None:
    """distributed sets its loggers to INFO when imported: keep its chatter out of the rows."""
    try:
        import distributed  # noqa: F401  (its import configures the loggers)
    except ImportError:
        return
    logging.getLogger("distributed").setLevel(logging.WARNING)


def _check_inputs(spec) -> None:
    """`farm run` reads results from the same paths the workers write, so its inputs must
    exist here too; say which one is missing before any task starts."""
    from ..errors import FarmError
    for flag, paths in (("--diagram", spec.diagrams), ("--library", [spec.library]),
                        ("--blend", [spec.blend]), ("--script", [spec.script])):
        for path in paths:
            if path and not Path(path).is_file():
                raise FarmError("no such file", where=f"{flag} {path}",
                                hint="give a path on storage every worker mounts at the "
                                     "same place")


def run_cmd(args: argparse.Namespace) -> int:
    from ..farm import RunOptions, build_tasks, run_batch
    from ..farm.contact_sheet import write_contact_sheet
    from ..farm.tasks import Launcher
    from ..progress import Progress
    spec = _spec(args, args.extra)
    tasks = build_tasks(spec)
    _check_inputs(spec)
    if args.backend == "dask" and not args.verbose:
        _quiet_dask()
    options = RunOptions(launcher=Launcher.detect(args.blender), retries=args.retries,
                         task_timeout=args.task_timeout, skip_existing=args.skip_existing)
    log.info("%d tasks (%d plays x %d seeds%s) on %s, each `%s ...`", len(tasks),
             len({t.play for t in tasks}), len(spec.seeds),
             " x variants" if len(tasks) > len(spec.diagrams) * len(spec.seeds) else "",
             args.scheduler or (f"{args.workers} local Dask workers" if args.backend == "dask"
                                else "this process"),
             " ".join(tasks[0].argv(options.launcher)[:3]))
    if not args.json:
        print(ROW.format(play="play", seed="seed", variant="variant", status="status",
                         feasible="feasible", violations="violations", seconds="seconds",
                         out="output"), flush=True)

    def progress(report: Progress) -> None:
        log.info("[farm %3.0f%%] %s", 100 * (report.fraction or 0.0), report.message)

    def on_result(result) -> None:
        if not args.json:
            print(_row(result), flush=True)

    try:
        results = run_batch(tasks, options, args.backend, scheduler=args.scheduler,
                            workers=args.workers, progress=progress, on_result=on_result)
    except KeyboardInterrupt:
        print("farm run: interrupted; running tasks were killed. Run the same command with "
              "--skip-existing to resume.", file=sys.stderr)
        return 1
    sheet = None
    if not args.no_contact_sheet and spec.still:
        sheet = write_contact_sheet(results, Path(spec.out) / "contact_sheet.png")
    failed = [r for r in results if r.failed]
    infeasible = [r for r in results if r.status == "infeasible"]
    for result in failed:
        print(failure_report(result), file=sys.stderr)
    if infeasible and not spec.allow_infeasible:
        print(f"farm run: no violation-free scene within the time limit for "
              f"{', '.join(r.name for r in infeasible)} (rendered, not retried; see each plan's "
              f"violations, raise --time-limit, or pass --allow-infeasible)", file=sys.stderr)
    if args.json:
        print(json.dumps({"tasks": [r.to_dict() for r in results], "failed": len(failed),
                          "infeasible": len(infeasible),
                          "contact_sheet": str(sheet) if sheet else None}, indent=1))
    else:
        ok = len(results) - len(failed) - len(infeasible)
        print(f"{ok} of {len(tasks)} tasks ok, {len(failed)} failed"
              + (f", {len(infeasible)} infeasible" if infeasible else "")
              + (f"; contact sheet {sheet}" if sheet else ""), flush=True)
    counted = failed + ([] if spec.allow_infeasible else infeasible)
    return 1 if counted or len(results) < len(tasks) else 0


def jobtype_cmd(args: argparse.Namespace) -> int:
    from ..farm.flamenco import JOB_TYPE, write_job_type
    from ..farm.tasks import DEFAULT_SCRIPT
    path = write_job_type(Path(args.out), script=args.script or str(DEFAULT_SCRIPT),
                          library=args.library, output_root=args.output_root)
    print(path)
    log.info("job type %r written; it must be in the `scripts` folder next to the "
             "flamenco-manager executable, then refresh the job types", JOB_TYPE)
    return 0


def submit_cmd(args: argparse.Namespace) -> int:
    from ..farm import build_tasks
    from ..farm.flamenco import Manager, submit_batch
    spec = _spec(args)
    tasks = build_tasks(spec)
    name = args.name or (f"{tasks[0].play} x {len(spec.seeds)} seeds" if len(spec.diagrams) == 1
                         else f"{len(spec.diagrams)} plays x {len(spec.seeds)} seeds")
    job = submit_batch(spec, Manager(args.manager), name=name, check_only=args.check,
                       priority=args.priority)
    if args.check:
        print(f"the manager compiles {name!r} ({len(tasks)} tasks here); nothing was stored")
    else:
        print(f"submitted {name!r} as job {job.get('id', '?')} ({len(tasks)} tasks)")
    return 0


def openjd_cmd(args: argparse.Namespace) -> int:
    from ..farm.openjd import write_template
    from ..farm.tasks import Launcher
    spec = _spec(args)
    launcher = Launcher.detect(args.blender) if args.blender else Launcher("blender", "blender")
    path, params = write_template(spec, launcher, Path(args.template), args.task_timeout)
    print(path)
    print(params)
    log.info("run it here with: openjd run %s -p file://%s", path, params)
    return 0
