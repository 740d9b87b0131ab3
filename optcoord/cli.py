"""The ``optcoord`` command (docs/cli.md).

Exit status: 0 the condition holds or the job succeeded; 1 it ran and the condition does not
hold; 2 the input cannot be used (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from optcoord import __version__
from optcoord.errors import OptcoordError, SpecError

__all__ = ["EXIT_FAILS", "EXIT_HOLDS", "EXIT_UNUSABLE", "main"]

EXIT_HOLDS = 0
EXIT_FAILS = 1
EXIT_UNUSABLE = 2

_SHOWN_TREE_EDGES = 20


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_UNUSABLE, f"{self.prog}: error: {message} (see --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="optcoord", description="Design and verify multiagent coordination.")
    parser.add_argument("--version", action="version", version=f"optcoord {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = commands.add_parser("demo", help="run the built-in examples, write DIR/index.html")
    demo.add_argument(
        "--out",
        default="optcoord-demo",
        metavar="DIR",
        help="output directory (default: ./optcoord-demo)",
    )

    check = commands.add_parser("check", help="check a condition of a problem file")
    checks = check.add_subparsers(dest="condition", required=True, parser_class=_Parser)
    comp = checks.add_parser("completeness", help="sequential completeness (Definitions 2-3)")
    comp.add_argument("file", metavar="FILE", help="problem file (.toml or .json)")
    comp.add_argument(
        "--window",
        type=_positive_int,
        metavar="W",
        help="check every window of W consecutive matrices (overrides the file)",
    )
    comp.add_argument("--json", action="store_true", help="print Verdict.to_dict() as JSON")
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _build_parser().parse_args(argv)
    try:
        if args.command == "demo":
            return _demo(args)
        return _check_completeness(args)
    except SpecError as exc:
        return _unusable(str(exc))
    except OptcoordError as exc:
        where = getattr(args, "file", None)
        return _unusable(f"{where}: {exc}" if where else str(exc))
    except OSError as exc:
        return _unusable(f"{exc.filename or ''}: {exc.strerror or exc}")


def _unusable(message: str) -> int:
    print(f"optcoord: {message}", file=sys.stderr)
    return EXIT_UNUSABLE


def _demo(args: argparse.Namespace) -> int:
    from optcoord.demo import run_demo

    agrees = run_demo(args.out)
    print(
        f"wrote {args.out}/index.html ({'all verdicts agree' if agrees else 'DISAGREEMENT'} "
        "with the report)"
    )
    return EXIT_HOLDS if agrees else EXIT_FAILS


def _check_completeness(args: argparse.Namespace) -> int:
    from optcoord.spec import load_problem
    from verify.completeness import check_sequence

    problem = load_problem(args.file)
    window = args.window if args.window is not None else problem.window
    if window is not None and not problem.network.periodic and window > len(problem.network):
        raise SpecError(
            args.file,
            "--window",
            f"a window of {window} is longer than the "
            f"{len(problem.network)} matrices of a finite sequence",
        )
    verdict = check_sequence(problem.network, window=window)
    if args.json:
        print(json.dumps(verdict.to_dict(), indent=2))
    else:
        print(_describe(verdict.to_dict()))
    return EXIT_HOLDS if verdict.holds else EXIT_FAILS


def _describe(d: dict[str, Any]) -> str:
    lines = [("HOLDS: " if d["holds"] else "DOES NOT HOLD: ") + d["message"]]
    if d["witness"]:
        for w in d["witness"]["windows"][:3]:
            tree = w["tree"]
            shown = ", ".join(f"{s}->{r}@S[{k}]" for s, r, k in tree[:_SHOWN_TREE_EDGES])
            more = (
                f" (+{len(tree) - _SHOWN_TREE_EDGES} more)" if len(tree) > _SHOWN_TREE_EDGES else ""
            )
            lines.append(
                f"  window from {w['start']}: root block {w['root_block']}; "
                f"spanning tree {shown or '(single agent)'}{more}"
            )
        extra = len(d["witness"]["windows"]) - 3
        if extra > 0:
            lines.append(f"  ... and {extra} more windows (use --json for all)")
    if d["counterexample"]:
        c = d["counterexample"]
        lines.append(
            f"  first failing window: start {c['first_failing_window']['start']}, "
            f"matrices {c['first_failing_window']['matrices']}"
        )
        lines.append(
            "  groups that receive from nobody outside themselves: "
            + "; ".join(str(g) for g in c["groups"])
        )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
