"""``grammar`` commands: check, suggest, sample, bootstrap, info (shared/specs/cli-and-plan.md).

Exit codes: 0 success, 1 the string or grammar is wrong (message on stderr says where), 2 bad
command line (argparse). ``--json`` prints exactly one JSON document on stdout.
"""

from __future__ import annotations

import argparse
import json
import logging
import random
import sys

from ..grammar import RolePattern, bootstrap, derivation_model, g_user, load_grammar

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser("grammar", help="check, suggest and sample action strings")
    sub = group.add_subparsers(dest="grammar_command", metavar="SUBCOMMAND")
    sub.required = True

    def common(p: argparse.ArgumentParser, start: bool = True) -> None:
        p.add_argument("--grammar", "-g", default="basketball",
                       help="grammar file or shipped name (basketball, carry); default basketball")
        if start:
            p.add_argument("--start", "-s", required=True,
                           help="start symbol or role, e.g. S_A or offense")
        p.add_argument("--json", action="store_true", help="one JSON document on stdout")

    p = sub.add_parser("check", help="exit 0 if the action string is in the language")
    common(p)
    p.add_argument("tokens", nargs="*", metavar="TOKEN")
    p.add_argument("--tree", action="store_true", help="also print the parse tree")
    p.set_defaults(handler=_check)

    p = sub.add_parser("suggest", help="terminals that can follow a prefix")
    common(p)
    p.add_argument("tokens", nargs="*", metavar="TOKEN")
    p.set_defaults(handler=_suggest)

    p = sub.add_parser("sample", help="a random derivation")
    common(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--length", type=float, default=8.0, help="expected string length")
    p.add_argument("--count", type=int, default=1)
    p.set_defaults(handler=_sample)

    p = sub.add_parser("bootstrap", help="a valid string that matches a role pattern")
    common(p)
    p.add_argument("--pattern", "-p", required=True,
                   help="role pattern, e.g. '(walk|run)* catch dribble* shoot'")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(handler=_bootstrap)

    p = sub.add_parser("info", help="symbols, start symbols, rules and warnings of a grammar")
    common(p, start=False)
    p.set_defaults(handler=_info)


def _emit(args: argparse.Namespace, doc: dict, text: str) -> None:
    if args.json:
        print(json.dumps(doc))
    else:
        print(text)


def _check(args: argparse.Namespace) -> int:
    grammar = load_grammar(args.grammar)
    start = grammar.start_symbol(args.start)
    report = grammar.diagnose(args.tokens, start)
    doc = {"valid": report.valid, "start": start, "length": len(args.tokens)}
    if report.valid:
        doc["parse_tree"] = report.tree.to_list()
        text = report.message() + (f"\n{report.tree}" if args.tree else "")
        _emit(args, doc, text)
        return 0
    doc.update({"fail_index": report.fail_index, "expected": sorted(report.expected),
                "unknown": list(report.unknown), "message": report.message()})
    if args.json:
        print(json.dumps(doc))
    print(f"error: {args.grammar} {start}: {report.message()}", file=sys.stderr)
    return 1


def _suggest(args: argparse.Namespace) -> int:
    grammar = load_grammar(args.grammar)
    start = grammar.start_symbol(args.start)
    report = grammar.diagnose(args.tokens, start)
    broken = report.fail_index is not None and report.fail_index < len(args.tokens)
    if broken:
        doc = {"next": [], "complete": False, "fail_index": report.fail_index,
               "message": report.message()}
        if args.json:
            print(json.dumps(doc))
        print(f"error: {args.grammar} {start}: the prefix {report.message()}", file=sys.stderr)
        return 1
    nxt = sorted(report.next if report.valid else report.expected)
    doc = {"next": nxt, "complete": report.valid}
    _emit(args, doc, ("next: " + " ".join(nxt) if nxt else "next: (nothing)")
          + ("\ncomplete: the prefix is already a valid string" if report.valid else ""))
    return 0


def _sample(args: argparse.Namespace) -> int:
    grammar = load_grammar(args.grammar)
    start = grammar.start_symbol(args.start)
    if args.length <= 0:
        print("error: --length must be positive", file=sys.stderr)
        return 2
    model = derivation_model(grammar, start, args.length)
    rng = random.Random(args.seed)
    samples = []
    for _ in range(max(1, args.count)):
        tree, log_p = model.derive(rng)
        samples.append({"action_string": tree.leaves(), "parse_tree": tree.to_list(),
                        "log_prob": log_p})
    doc = {"start": start, "seed": args.seed, "expected_length": args.length,
           "samples": samples}
    _emit(args, doc, "\n".join(" ".join(s["action_string"]) or "(empty string)"
                               for s in samples))
    return 0


def _bootstrap(args: argparse.Namespace) -> int:
    grammar = load_grammar(args.grammar)
    start = grammar.start_symbol(args.start)
    pattern = RolePattern.parse(args.pattern)
    tree = bootstrap(grammar, start, pattern, random.Random(args.seed))
    tokens = tree.leaves()
    doc = {"start": start, "pattern": str(pattern), "action_string": tokens,
           "parse_tree": tree.to_list(), "g_user": g_user(pattern, tokens)}
    _emit(args, doc, " ".join(tokens))
    return 0


def _info(args: argparse.Namespace) -> int:
    grammar = load_grammar(args.grammar)
    rules = {scope: [r.describe() for r in rs] for scope, rs in grammar.rule_table.items()}
    doc = {"name": grammar.name, "file": grammar.source, "starts": grammar.starts,
           "terminals": list(grammar.terminals), "nonterminals": list(grammar.nonterminals),
           "productions": [str(p) for p in grammar.productions], "rules": rules,
           "objects": list(grammar.objects), "warnings": list(grammar.warnings)}
    lines = [f"grammar {grammar.name} ({grammar.source})",
             "starts: " + ", ".join(f"{r} -> {s}" for r, s in grammar.starts.items()),
             f"{len(grammar.nonterminals)} nonterminals, {len(grammar.terminals)} terminals, "
             f"{len(grammar.productions)} productions"]
    lines += [f"rule {k}: {', '.join(v)}" for k, v in rules.items()]
    lines += [f"warning: {w}" for w in grammar.warnings]
    _emit(args, doc, "\n".join(lines))
    return 0
