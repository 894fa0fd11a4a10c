"""``text parse``, ``text map`` and ``text animate``: scripts to action chains and plans."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import MotionGrammarError, TextError


def register(sub: argparse._SubParsersAction) -> None:
    text = sub.add_parser("text", help="text to animation (scripts)")
    cmds = text.add_subparsers(dest="text_command", metavar="SUBCOMMAND")
    cmds.required = True

    parse = cmds.add_parser("parse", help="print the per-character action chains of a script")
    parse.add_argument("--file", type=Path, help="script file (default: standard input)")
    parse.add_argument("--json", action="store_true", help="print JSON on stdout")
    parse.set_defaults(handler=_parse)

    mapping = cmds.add_parser("map", help="posterior over the library's labels per verb")
    mapping.add_argument("verbs", nargs="+", metavar="VERB")
    mapping.add_argument("--library", help="action library (default: the shipped sample)")
    mapping.add_argument("--tau", type=float, default=0.1, help="softmax temperature")
    mapping.add_argument("--aggressiveness", type=float, default=0.0)
    mapping.add_argument("--activeness", type=float, default=0.0)
    mapping.add_argument("--json", action="store_true", help="print JSON on stdout")
    mapping.set_defaults(handler=_map)


def _read_script(path: Path | None) -> str:
    if path is None:
        return sys.stdin.read()
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TextError(f"cannot read the script: {exc.strerror}", where=str(path)) from exc


def _parse(args: argparse.Namespace) -> int:
    from ..text import extract_script
    parsed = extract_script(_read_script(args.file))
    for problem in parsed.problems:
        print(f"warning: {problem}", file=sys.stderr)
    if args.json:
        print(json.dumps(parsed.to_json(), indent=2))
    else:
        for character in parsed.characters:
            chain = " -> ".join(a.phrase + (f"({a.object})" if a.object else "")
                                for a in character.actions)
            print(f"{character.name}: {chain}")
    return 0


def library_labels(library_arg: str | None) -> list[str]:
    """Labels (terminals) of the given library, or of the shipped sample library."""
    from ..library import load_library
    try:
        from ..library import default_library_path
    except ImportError:  # pragma: no cover - older library module
        default_library_path = None
    if library_arg is None:
        if default_library_path is None:
            raise MotionGrammarError("no library given", hint="pass --library LIB")
        library_arg = str(default_library_path())
    return sorted(load_library(library_arg).terminals())


def _map(args: argparse.Namespace) -> int:
    from ..text import MotionPrior, VerbMapper
    if args.tau <= 0:
        print("error: --tau must be positive", file=sys.stderr)
        return 2
    mapper = VerbMapper(library_labels(args.library), tau=args.tau)
    prior = MotionPrior(args.aggressiveness, args.activeness)
    results = [mapper.map(v, prior) for v in args.verbs]
    for note in mapper.notes + [r.note for r in results if r.note]:
        print(f"warning: {note}", file=sys.stderr)
    if args.json:
        print(json.dumps({"verbs": [r.to_json() for r in results]}, indent=2))
    else:
        for r in results:
            top = ", ".join(f"{label} {p:.3f}" for label, p in r.ranked()[:5])
            print(f"{r.verb}: {top}")
    return 0
