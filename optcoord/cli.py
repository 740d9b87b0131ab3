"""The ``optcoord`` command (docs/cli.md).

Exit status: 0 the condition holds or the job succeeded; 1 it ran and the condition does not
hold; 2 the input cannot be used (one line on stderr, no traceback); 130 or 143 the run was
stopped by SIGINT or SIGTERM (one line, no result written).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from optcoord import interrupts, limits, progress
from optcoord.cli_parser import build_parser
from optcoord.errors import Interrupted, OptcoordError, OutputError, SpecError
from optcoord.io.staged_output import (
    claim_output,
    lock_output,
    release_outputs,
    staged_directory,
    write_files,
)
from verify.inputs import InvalidInput

__all__ = ["EXIT_FAILS", "EXIT_HOLDS", "EXIT_UNUSABLE", "main"]

EXIT_HOLDS = 0
EXIT_FAILS = 1
EXIT_UNUSABLE = 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    A SIGINT or SIGTERM at any point, inside a solver included, stops the run with one line
    and exit 130 or 143; no output directory is left behind (docs/cli.md, "Exit status").
    """
    args = build_parser().parse_args(argv)
    progress.set_quiet(getattr(args, "quiet", False))
    with interrupts.handling():
        try:
            status = _run(args)
            interrupts.raise_if_interrupted()  # a solver may have swallowed the signal
            return status
        except Interrupted as exc:
            return _interrupted(exc.signal_number)
        except Exception:
            number = interrupts.received()
            if number is not None:  # the signal surfaced as a solver's own exception
                return _interrupted(number)
            raise


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the flush at exit does not fail again (the recipe of
    the Python docs, "Note on SIGPIPE")."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _interrupted(number: int) -> int:
    name = signal.Signals(number).name
    print(f"optcoord: interrupted by {name}; no result was written", file=sys.stderr)
    return interrupts.exit_status(number)


def _budgeted(args: argparse.Namespace) -> int:
    """The command, with a run past the time budget turned into exit 2 and one line (named
    here, while the limits are in force); other signals go on to :func:`main`."""
    try:
        status = _dispatch(args)
        interrupts.raise_if_interrupted()  # a solver may have swallowed the signal
        return status
    except Interrupted as exc:
        number: int | None = exc.signal_number
    except Exception:
        number = interrupts.received()  # the signal surfaced as a solver's own exception
        if number is None:
            raise
    if number is not None and number != signal.SIGALRM:
        raise Interrupted(number)
    interrupts.acknowledge()
    return _unusable(f"{_over_budget()}; no result was written")


def _over_budget() -> str:
    seconds = limits.current().seconds
    return (
        f"stopped after {seconds:g} s, the time budget seconds = {seconds:g} "
        "(raise it with --limit seconds=VALUE)"
    )


def _run(args: argparse.Namespace) -> int:
    try:
        bounds = limits.DEFAULTS
        for text in args.limit:
            bounds = limits.parse_limit(text, bounds)
        with limits.using(bounds), interrupts.time_budget(bounds.seconds):
            return _budgeted(args)
    except (SpecError, OutputError) as exc:
        return _unusable(str(exc))
    except (OptcoordError, InvalidInput) as exc:
        where = getattr(args, "file", None)
        return _unusable(f"{where}: {exc}" if where else str(exc))
    except BrokenPipeError:  # the reader of stdout went away (e.g. `| head`)
        _silence_stdout()
        return EXIT_UNUSABLE
    except OSError as exc:  # an OSError no reader or writer named: name what the command writes
        return _unusable(f"{exc.filename or _destination(args)}: {exc.strerror or exc}")
    finally:
        release_outputs()


def _destination(args: argparse.Namespace) -> str:
    """What the command writes (or else reads), to name in a message about the disk."""
    for name in ("out", "campaign_out", "record", "problem_out", "file"):
        value = getattr(args, name, None)
        if value:
            return str(value)
    return "optcoord"


def _dispatch(args: argparse.Namespace) -> int:
    if getattr(args, "out", None) is not None:  # checked and locked before any work
        claim_output(args.out, force=args.force)
    if args.command == "demo":
        return _demo(args)
    if args.command == "study":
        return _study(args)
    if args.command == "campaign":
        return _campaign(args)
    if args.command == "draw":
        return _draw(args)
    if args.command == "robotarium":
        return _robotarium(args)
    return _job(args)


def _job_name(args: argparse.Namespace) -> str:
    if args.command == "check":
        return "check_gains" if args.condition == "gains" else "check_completeness"
    return "synth_gains" if args.command == "synth" else str(args.command)


_OPTIONS = (
    *("window", "theorem", "objective", "horizon", "method", "basis", "information", "data"),
    *(
        "quadrature",
        "interval",
        "tolerance",
        "state_noise",
        "mapping",
        "algorithm",
        "gamma",
        "run_dir",
    ),
    *("record", "force", "episodes", "dt", "noise", "seed"),
)
"""The flags a job reads as options (each job takes the ones it knows)."""


def _job(args: argparse.Namespace) -> int:
    """A command that is a job (:data:`~optcoord.jobs.registry.JOBS`): prepare, run, write, and
    print; exit 0 exactly when the outcome holds."""
    from optcoord.jobs.registry import JOBS

    name = _job_name(args)
    job = JOBS[name]
    options = {k: getattr(args, k) for k in _OPTIONS if getattr(args, k, None) is not None}
    problem = _loader(name)(args.file)
    outcome = job.run(job.prepare(problem, options), show_progress=True)
    destination = str(args.record if name == "record" else getattr(args, "out", ""))
    wrote = job.write(outcome, destination) if job.writes else ""
    for line in job.lines(outcome, as_json=getattr(args, "json", False)):
        print(line)
    if wrote:
        print(wrote)
    return EXIT_HOLDS if outcome.holds else EXIT_FAILS


def _robotarium(args: argparse.Namespace) -> int:
    """``optcoord robotarium FILE --out DIR [--simulate]`` (docs/robotarium.md): exit 0 when
    the experiment is written (and, with --simulate, every check holds)."""
    from optcoord.io.documents import read_document
    from optcoord.io.problem_applications import (
        coverage_from_dict,
        formation_from_dict,
        is_coverage,
        is_formation,
    )
    from optcoord.robotarium.experiment import experiment, simulate, write_experiment

    data = read_document(args.file)
    if not (is_formation(data) or is_coverage(data)):
        raise SpecError(args.file, "formation", "expected a [formation] or a [coverage] file")
    read = formation_from_dict if is_formation(data) else coverage_from_dict
    found = experiment(read(data, source=str(args.file)))
    if args.simulate:
        found = simulate(found)
    names = write_experiment(args.out, found)
    design = found.design
    print(
        f"{design.kind} at scale {design.placement.scale:.4g}: {design.iterations} iterations "
        f"at most, main.py of {found.main.count(chr(10))} lines"
    )
    if not design.reference["holds"]:
        print(
            "NOTE: optcoord's own run of the placed design does not pass its checks "
            f"(`optcoord {design.kind} FILE` says why); the experiment is written all the same"
        )
    for v in (found.verdicts or {}).values():
        print(("HOLDS: " if v.holds else "VIOLATED: ") + v.message)
    print(f"wrote {args.out}/" + ", ".join(names))
    return EXIT_HOLDS if found.verdicts is None or found.holds else EXIT_FAILS


def _loader(job: str) -> Callable[[str], Any]:
    """The reader of the file a job takes."""
    from optcoord.io import problem_applications, problem_file

    if job in ("formation", "coverage"):
        return getattr(problem_applications, f"load_{job}")
    return (
        problem_file.load_any
        if job in ("pi", "optimality", "record")
        else problem_file.load_problem
    )


def _campaign(args: argparse.Namespace) -> int:
    from optcoord.campaign.engine import run_campaign
    from optcoord.campaign.rows import read_results
    from optcoord.campaign.spec import load_campaign
    from optcoord.campaign.summary import write_summary

    if args.file == "summary" and args.results is not None:
        return _campaign_summary(args.results)
    if args.file == "summary" and not os.path.exists(args.file):
        raise SpecError("command line", "DIR", "expected the results folder after `summary`")
    if args.results is not None:
        raise SpecError("command line", args.results, "unexpected: give DIR with --out DIR")
    if args.campaign_out is None:
        raise SpecError("command line", "--out", "required: the results folder (--out DIR)")
    lock_output(args.campaign_out)  # a second campaign on the folder is refused at once
    campaign = load_campaign(args.file)
    outcome = run_campaign(
        campaign, args.campaign_out, scheduler=args.scheduler, workers=args.workers
    )
    print(
        f"{outcome.total} tasks: {outcome.skipped} already done (skipped), {outcome.ran} run "
        f"now, {outcome.errors} errors, in {outcome.seconds:.1f} s"
    )
    if outcome.interrupted:
        number = interrupts.acknowledge() or signal.SIGINT
        why = _over_budget() if number == signal.SIGALRM else "interrupted"
        print(
            f"optcoord: {why}; the {outcome.skipped + outcome.ran} finished rows are kept "
            f"in {args.campaign_out}/results: run the same command again to resume",
            file=sys.stderr,
        )
        return EXIT_UNUSABLE if number == signal.SIGALRM else interrupts.exit_status(number)
    summary = write_summary(campaign, read_results(args.campaign_out), args.campaign_out)
    for m in summary["methods"]:
        f = m["failure"]
        print(f"  {m['method']}: {f['count']} of {f['of']} fail ({m['errors']} errors)")
    print(f"wrote {args.campaign_out}/results/, summary.json, summary.html")
    return EXIT_HOLDS


def _campaign_summary(directory: str) -> int:
    """``optcoord campaign summary DIR``: summary.json and summary.html from the rows written so
    far (a running campaign writes whole parts only), for the campaign DIR belongs to."""
    from optcoord.campaign.engine import bound_campaign
    from optcoord.campaign.rows import read_results
    from optcoord.campaign.summary import write_summary

    campaign = bound_campaign(directory)
    table = read_results(directory)
    summary = write_summary(campaign, table, directory)
    total = campaign.seeds * len(campaign.methods)
    print(f"{summary['rows']} of {total} tasks done so far")
    for m in summary["methods"]:
        f = m["failure"]
        print(f"  {m['method']}: {f['count']} of {f['of']} fail ({m['errors']} errors)")
    print(f"wrote {directory}/summary.json, summary.html")
    return EXIT_HOLDS


def _draw(args: argparse.Namespace) -> int:
    from optcoord.campaign.generator import draw_problem
    from optcoord.campaign.spec import load_campaign

    campaign = load_campaign(args.file)
    target = Path(args.problem_out)
    if target.exists() and not args.force:
        raise SpecError("command line", "--out", f"{target} exists: give --force to replace it")
    data, _ = draw_problem(campaign, args.seed)
    write_files({target: json.dumps(data, indent=2).encode()})
    print(f"wrote {target} (seed {args.seed} of {args.file})")
    return EXIT_HOLDS


def _unusable(message: str) -> int:
    print(f"optcoord: {message}", file=sys.stderr)
    return EXIT_UNUSABLE


def _demo(args: argparse.Namespace) -> int:
    from studies.demo import run_demo

    agrees = run_demo(args.out, quick=args.quick)
    print(
        f"wrote {args.out}/index.html ({'all verdicts agree' if agrees else 'DISAGREEMENT'} "
        "with the report)"
    )
    return EXIT_HOLDS if agrees else EXIT_FAILS


def _study(args: argparse.Namespace) -> int:
    from studies import STUDIES, claim_lines, claims_agree, run_study

    if args.name != "all":
        return _one_study(args.name, args.out, quick=args.quick, shown=args.out)
    agree = True
    with (
        staged_directory(args.out) as stage,  # the whole set, or nothing
        progress.bar(len(STUDIES), "studies", unit="study") as bar,
    ):
        summaries = {}
        for k, name in enumerate(STUDIES, 1):
            bar.set_postfix_str(name)
            started = time.perf_counter()
            summaries[name] = run_study(name, stage / name, quick=args.quick)
            bar.update(1)
            seconds = time.perf_counter() - started
            progress.line(f"study {name}: done in {seconds:.1f} s ({k} of {len(STUDIES)})")
    for name, summary in summaries.items():
        print(f"study {name}:")
        for line in claim_lines(summary):
            print(f"  {line}")
        agree = agree and claims_agree(summary)
    print(f"wrote {args.out}/ ({len(summaries)} studies, each with its summary.json)")
    return EXIT_HOLDS if agree else EXIT_FAILS


def _one_study(name: str, out: str, *, quick: bool, shown: str) -> int:
    from studies import claim_lines, claims_agree, run_study

    with progress.bar(None, f"study {name}{' (quick)' if quick else ''}", unit="study"):
        summary = run_study(name, out, quick=quick)
    for line in claim_lines(summary):
        print(f"  {line}")
    print(f"wrote {shown}/summary.json")
    return EXIT_HOLDS if claims_agree(summary) else EXIT_FAILS


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
