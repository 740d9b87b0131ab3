"""The grammar of the ``optcoord`` command line: every command, flag and type (docs/cli.md).

:mod:`optcoord.cli` dispatches what :func:`build_parser` parses.
"""

from __future__ import annotations

import argparse
from typing import Any, NoReturn

from optcoord._version import __version__
from optcoord.consensus.names import OBJECTIVES

__all__ = ["EXIT_LEGEND", "EXIT_UNUSABLE", "Parser", "build_parser"]

EXIT_UNUSABLE = 2


EXIT_LEGEND = """exit status:
  0        the condition holds / the job succeeded
  1        it ran and the condition does not hold
  2        unusable input (one line naming the file, the key and what was expected)
  130/143  stopped by SIGINT/SIGTERM (docs/cli.md)"""


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Shows every meaningful default (not None, False or empty) and keeps the exit-status
    legend's lines."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" in text
            or default in (None, False, [], argparse.SUPPRESS)
            or action.option_strings == []
            or "default" in text
        ):
            return action.help
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps; every help page shows the
    defaults and the exit-status legend."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        if kwargs.get("add_help", True):
            kwargs.setdefault("epilog", EXIT_LEGEND)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Exit with status 2 and one line: the usage error and where to look (``--help``)."""
        self.exit(EXIT_UNUSABLE, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    # Long on purpose: the argparse declaration of every command, flat by design: one place to
    # read the whole command line.
    parser = Parser(prog="optcoord", description="Design and verify multiagent coordination.")
    parser.add_argument("--version", action="version", version=f"optcoord {__version__}")
    common = Parser(add_help=False)
    common.add_argument(
        "--limit",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="raise a resource limit, e.g. agents=5000000 (docs/limits.md); repeatable",
    )
    common.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bars (they are drawn on stderr only when it is a terminal)",
    )
    commands = Subcommands(
        parser.add_subparsers(dest="command", required=True, parser_class=Parser), common
    )

    demo = commands.add_parser("demo", help="run the built-in examples, write DIR/index.html")
    add_out(demo, "output directory (default: ./optcoord-demo)", default="optcoord-demo")
    demo.add_argument(
        "--quick", action="store_true", help="every study at reduced size (as the tests run it)"
    )

    checks = commands.add_group("check", "condition", help="check a condition of a problem file")
    comp = checks.add_parser(
        "completeness",
        help="sequential completeness (Definitions 2-3)",
        file="problem file (.toml or .json)",
    )
    comp.add_argument(
        "--window",
        type=positive_int,
        metavar="W",
        help="check every window of W consecutive matrices (default: the file's window, else "
        "one period of a periodic sequence and the whole of a finite one)",
    )
    comp.add_argument("--json", action="store_true", help="print Verdict.to_dict() as JSON")

    gains = checks.add_parser(
        "gains",
        help="re-check a run directory (Theorem 1/2 conditions)",
        file="problem file (.toml or .json)",
    )
    gains.add_argument("run_dir", metavar="RUN_DIR", help="directory with run.npz (and run.json)")
    add_theorem(gains, "run.json's theorem, else the file's [gains] theorem")
    gains.add_argument("--json", action="store_true", help="print the verdicts as JSON")

    synths = commands.add_group("synth", "what", help="synthesise controller gains")
    sg = synths.add_parser(
        "gains",
        help="Theorem 1/2 sign-consensus gains, simulated and checked",
        file="problem file (.toml or .json)",
    )
    add_theorem(sg, "[gains] theorem")
    sg.add_argument(
        "--objective", choices=OBJECTIVES, help=f"default: [gains] objective, or {OBJECTIVES[0]}"
    )
    add_horizon(sg, "[gains] horizon, or 100 periods")
    add_out(sg, "run directory to write")

    pi = commands.add_parser(
        "pi",
        help="multiagent policy iteration (report Sec. 5.1)",
        file="problem file with [[agents]] and [cost]",
    )
    add_iteration(pi)
    pi.add_argument(
        "--data",
        metavar="REC",
        help="learn off-policy from this record (docs/records.md), without the model "
        "(default: none, iterate on the model)",
    )
    add_record_flags(pi)
    pi.add_argument(
        "--algorithm",
        choices=("off-policy", "on-policy", "output-error", "q-learning"),
        default="off-policy",
        help="with --data: how to learn from the record (output-error: identify linear "
        "agents, then iterate on the model; docs/policy-iteration.md)",
    )
    pi.add_argument("--gamma", type=float, default=0.98, help="discount (q-learning)")
    add_out(pi, "output directory")

    rec = commands.add_parser(
        "record",
        help="simulate the agents into a record (docs/records.md)",
        file="problem file with [[agents]] and [cost]",
    )
    rec.add_argument("--out", dest="record", required=True, metavar="REC", help=".npz or .csv")
    rec.add_argument("--force", action="store_true", help="replace an existing REC")
    rec.add_argument(
        "--episodes", type=positive_int, default=1, metavar="E", help="episodes to simulate"
    )
    rec.add_argument(
        "--horizon", type=positive_float, default=10.0, metavar="T", help="seconds per episode"
    )
    rec.add_argument(
        "--dt", type=positive_float, default=0.01, metavar="H", help="sampling step in seconds"
    )
    rec.add_argument("--noise", type=float, default=0.5, metavar="A", help="probing amplitude")
    rec.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")

    opt = commands.add_parser(
        "optimality",
        help="policy iteration + the optimality report",
        file="problem file with [[agents]] (initial) and [cost]",
    )
    add_iteration(opt)
    opt.add_argument(
        "--data",
        metavar="REC",
        help="compare the policy learned from this record (default: none, the model's)",
    )
    add_record_flags(opt)
    opt.add_argument(
        "--algorithm",
        choices=("off-policy", "output-error"),
        default="off-policy",
        help="with --data: how to learn from the record (output-error: identify linear "
        "agents, then iterate on the model)",
    )
    add_out(opt, "output directory")

    camp = commands.add_parser(
        "campaign",
        help="run a verification campaign on Dask (docs/campaigns.md)",
        file="campaign file (TOML or JSON); or `summary` followed by DIR",
    )
    camp.add_argument(
        "results",
        nargs="?",
        metavar="DIR",
        help="with FILE `summary`: write DIR's summary from the rows so far (the campaign may "
        "still run; default: none)",
    )
    camp.add_argument(
        "--out",
        dest="campaign_out",
        metavar="DIR",
        help="results folder (resumed when run again); required to run a campaign (default: none)",
    )
    camp.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="tcp://HOST:PORT or a scheduler file of an existing Dask cluster "
        "(default: a local cluster)",
    )
    camp.add_argument(
        "--workers",
        type=positive_int,
        metavar="W",
        help="local worker processes (default: one per core)",
    )
    draw = commands.add_parser(
        "draw", help="write the problem file of one campaign seed", file="campaign file"
    )
    draw.add_argument(
        "--seed", type=nonnegative_int, required=True, help="the campaign seed, an integer >= 0"
    )
    draw.add_argument(
        "--out",
        dest="problem_out",
        required=True,
        metavar="PROBLEM.json",
        help="the problem file to write (JSON)",
    )
    draw.add_argument("--force", action="store_true", help="replace an existing file")

    add_application_commands(commands)

    from studies import STUDIES

    study = commands.add_parser("study", help="reproduce a simulation of the report")
    study.add_argument(
        "name",
        choices=[*STUDIES, "all"],
        metavar="NAME|all",
        help=f"one of {', '.join(STUDIES)}, or all",
    )
    study.add_argument("--quick", action="store_true", help="reduced size (as the tests run it)")
    add_out(study, "output directory (all: one subdirectory per study)")
    return parser


def add_application_commands(commands: Subcommands) -> None:
    """``formation``, ``coverage`` and ``robotarium`` (docs/applications.md)."""
    form = commands.add_parser(
        "formation",
        help="simulate and check a [formation] file (sign law or chained form)",
        file="formation file (.toml or .json)",
    )
    add_horizon(form, "the file's formation.horizon")
    form.add_argument(
        "--tolerance",
        type=positive_float,
        metavar="TOL",
        help="largest shape error accepted at the end (default: 1e-6 of the shape's size)",
    )
    add_out(form, "run directory to write")
    cov = commands.add_parser(
        "coverage",
        help="deploy and check a [coverage] file (Voronoi coverage)",
        file="coverage file (.toml or .json)",
    )
    cov.add_argument(
        "--tolerance",
        type=positive_float,
        metavar="TOL",
        help="largest distance to a centroid accepted at the end (default: 1e-4 of the "
        "region's diameter)",
    )
    add_out(cov, "run directory to write")
    robo = commands.add_parser(
        "robotarium",
        help="write a Robotarium experiment (main.py) for a formation or coverage file",
        file="formation or coverage file (.toml or .json)",
    )
    robo.add_argument(
        "--simulate",
        action="store_true",
        help="run main.py in the Robotarium simulator (rps) here and check it (default: off)",
    )
    add_out(robo, "experiment directory to write (main.py, design.json)")


def add_horizon(parser: argparse.ArgumentParser, default: str) -> None:
    """``--horizon T``, the seconds a command simulates (``default``: what it takes without)."""
    parser.add_argument(
        "--horizon",
        type=positive_float,
        metavar="T",
        help=f"seconds to simulate (default: {default})",
    )


def add_out(parser: argparse.ArgumentParser, text: str, *, default: str | None = None) -> None:
    """``--out DIR`` and ``--force`` (docs/cli.md, "Output directories")."""
    parser.add_argument(
        "--out", required=default is None, default=default, metavar="DIR", help=text
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into a DIR that holds files optcoord did not write (they are kept)",
    )


def add_iteration(parser: argparse.ArgumentParser) -> None:
    """``--method``, ``--basis`` and ``--information``: how policy iteration runs."""
    from optcoord.optimal.names import BASES, PI_METHODS

    parser.add_argument(
        "--method",
        choices=PI_METHODS,
        default="model",
        help="model: policy evaluation (29); data: Algorithm 1 (33)/(38)",
    )
    parser.add_argument("--basis", choices=BASES, default="quadratic", help="value basis")
    add_information(parser)


def add_information(parser: argparse.ArgumentParser) -> None:
    """``--information``: each agent's value basis over its neighbours or every agent."""
    parser.add_argument(
        "--information",
        choices=("neighbours", "full"),
        default="neighbours",
        help="each agent's value basis over its neighbours (the report's) or every agent "
        "(values that are not local: directed rings, chords)",
    )


def add_record_flags(parser: argparse.ArgumentParser) -> None:
    """How a record is integrated, with ``--data`` (defaults: ``OffPolicySettings``')."""
    from optcoord.optimal.names import QUADRATURES

    parser.add_argument(
        "--quadrature", choices=QUADRATURES, help="with --data: the rule (default simpson)"
    )
    parser.add_argument(
        "--interval",
        type=int,
        metavar="S",
        help="with --data: steps per interval (default 10, or chosen from the data on a noisy "
        "record)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        metavar="T",
        help="with --data: largest estimated relative error of a converged value (and "
        "residual of a noise-free record's equations; default 1e-3)",
    )
    parser.add_argument(
        "--state-noise",
        type=float,
        metavar="SIGMA",
        help="with --data: the standard deviation of the noise on the recorded states (0: "
        "exact; default: estimated from the record)",
    )
    parser.add_argument(
        "--mapping",
        metavar="MAP",
        help="with --data a ROS 2 bag or MCAP file: which topic and field is which state or "
        "input (docs/records.md; default: none, required with a bag or MCAP file)",
    )


def add_theorem(parser: argparse.ArgumentParser, first: str) -> None:
    """``--theorem {1,2}``, whose default is ``first``, else 2 on a network with delays and 1
    without."""
    parser.add_argument(
        "--theorem",
        type=int,
        choices=(1, 2),
        help=f"default: {first}, else 2 on a network with delays and 1 without",
    )


class Subcommands:
    """Adds subcommands that all take the common flags (``--limit``)."""

    def __init__(self, action: Any, common: argparse.ArgumentParser) -> None:
        self.action, self.common = action, common

    def add_parser(
        self, name: str, *, leaf: bool = True, file: str | None = None, **kwargs: Any
    ) -> argparse.ArgumentParser:
        """A subcommand; ``leaf=False`` for one that only groups others (``check``, ``synth``),
        so that a flag given before the inner command is not reset by its default; ``file``,
        the help of its ``FILE`` argument (the file it reads)."""
        parents = [self.common] if leaf else []
        parser: argparse.ArgumentParser = self.action.add_parser(name, parents=parents, **kwargs)
        if file is not None:
            parser.add_argument("file", metavar="FILE", help=file)
        return parser

    def add_group(self, name: str, dest: str, *, help: str) -> Subcommands:
        """A subcommand that groups others (``check completeness``, ``synth gains``): the
        inner command's name is ``dest``."""
        group = self.add_parser(name, leaf=False, help=help)
        inner = group.add_subparsers(dest=dest, required=True, parser_class=Parser)
        return Subcommands(inner, self.common)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def _int_at_least(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (a random seed)."""
    return _int_at_least(text, 0, "an integer >= 0")


def positive_int(text: str) -> int:
    return _int_at_least(text, 1, "a positive integer")
