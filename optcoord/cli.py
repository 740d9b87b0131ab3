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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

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

_SHOWN_TREE_EDGES = 20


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
    if args.command == "synth":
        return _synth_gains(args)
    if args.command == "study":
        return _study(args)
    if args.command == "pi":
        return _pi(args)
    if args.command == "optimality":
        return _optimality(args)
    if args.command == "record":
        return _record(args)
    if args.command == "campaign":
        return _campaign(args)
    if args.command == "draw":
        return _draw(args)
    if args.condition == "gains":
        return _check_gains(args)
    return _check_completeness(args)


def _campaign(args: argparse.Namespace) -> int:
    from optcoord.campaign.engine import read_results, run_campaign
    from optcoord.campaign.spec import load_campaign
    from optcoord.campaign.summary import write_summary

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


def _iterations(bar: Any) -> Any:
    """An ``on_iteration(l, change)`` that moves a progress bar."""

    def moved(iteration: int, change: float) -> None:
        bar.update(iteration - bar.n)
        bar.set_postfix_str(f"change {change:.2e}", refresh=False)

    return moved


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


def _check_completeness(args: argparse.Namespace) -> int:
    from optcoord.io.problem_file import load_problem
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
    net = problem.network
    verdict = check_sequence(net.sparse_matrices(), window=window, periodic=net.periodic)
    if args.json:
        print(json.dumps(verdict.to_dict(), indent=2))
    else:
        print(_describe(verdict.to_dict()))
    return EXIT_HOLDS if verdict.holds else EXIT_FAILS


def _synth_gains(args: argparse.Namespace) -> int:
    from optcoord.io.problem_file import load_problem
    from optcoord.jobs.synth_gains import run_sign_consensus, write_run

    problem = load_problem(args.file)
    with progress.bar(None, "simulating", unit="s") as bar:

        def simulated(t: float) -> None:
            bar.update(t - bar.n)

        run = run_sign_consensus(
            problem,
            theorem=args.theorem,
            objective=args.objective,
            horizon=args.horizon,
            progress=simulated,
        )
    info = write_run(args.out, problem, run)
    print(f"{run.trajectory.message}; final spread {info['spread_final']}")
    print(("HOLDS: " if run.gain_conditions.holds else "VIOLATED: ") + run.gain_conditions.message)
    print(("HOLDS: " if run.lyapunov.holds else "VIOLATED: ") + run.lyapunov.message)
    print(("HOLDS: " if run.consistency.holds else "VIOLATED: ") + run.consistency.message)
    if run.filippov is not None:  # why the proof points failed: the proof, or the choice made
        print(("NOTE: " if run.filippov.holds else "PROOF STEP FAILS: ") + run.filippov.message)
    if not run.trajectory.success:
        print(f"STOPPED: {run.trajectory.status}: {run.trajectory.message}")
    print(f"wrote {args.out}/run.npz, run.json, run.png")
    return EXIT_HOLDS if run.holds else EXIT_FAILS


def _pi(args: argparse.Namespace) -> int:
    from optcoord.io.problem_file import load_any
    from optcoord.jobs.pi import run_pi, write_pi
    from optcoord.model.game import GameProblem

    problem = load_any(args.file)
    game = isinstance(problem, GameProblem)
    if args.data is not None:
        return _pi_from_record(args, problem)
    with progress.bar(None, "policy iteration", unit="iteration") as bar:
        result, origin = run_pi(
            problem, method=args.method, basis=args.basis, on_iteration=_iterations(bar)
        )
    write_pi(args.out, result, method=args.method, origin=origin, players=game)
    print(f"{result.status.upper()}: {result.message}")
    print(f"initial policy: {origin}")
    for i, theta in enumerate(result.theta):
        who = "player" if game else "agent"
        print(f"  {who} {i}: theta = {np.array2string(theta, precision=6)}")
    print(f"wrote {args.out}/pi.json")
    return EXIT_HOLDS if result.success else EXIT_FAILS


def _record(args: argparse.Namespace) -> int:
    from optcoord.io.problem_file import load_any
    from optcoord.io.records import check_destination, write_record
    from optcoord.jobs.record import make_record, prepare_record

    check_destination(args.record, force=args.force)  # before any work
    problem = load_any(args.file)
    plan = prepare_record(
        problem,
        episodes=args.episodes,
        horizon=args.horizon,
        dt=args.dt,
        noise=args.noise,
        seed=args.seed,
    )
    try:
        record = make_record(problem, plan)
    except RuntimeError as exc:
        print(f"NON_FINITE: {exc}; nothing written")
        return EXIT_FAILS
    write_record(args.record, record, force=args.force)
    print(f"recorded {args.episodes} episode(s) of {record.t.size // args.episodes} samples")
    print(f"policy: {plan.origin}; probing amplitude {args.noise:g}; wrote {args.record}")
    return EXIT_HOLDS


def _pi_from_record(args: argparse.Namespace, problem: Any) -> int:
    from optcoord.jobs.learn import learn_and_write

    result, origin = learn_and_write(
        problem,
        args.data,
        args.out,
        basis=args.basis,
        rule=args.quadrature,
        per=args.interval,
        algorithm=args.algorithm,
        gamma=args.gamma,
    )
    print(f"{result.status.upper()}: {result.message}")
    print(f"learned {args.algorithm} from {args.data}; policy: {origin}")
    from optcoord.model.game import GameProblem

    who = "player" if isinstance(problem, GameProblem) else "agent"
    for i, theta in enumerate(result.theta):
        print(f"  {who} {i}: theta = {np.array2string(theta, precision=6)}")
    print(f"wrote {args.out}/pi.json")
    return EXIT_HOLDS if result.success else EXIT_FAILS


def _optimality(args: argparse.Namespace) -> int:
    from optcoord.io.optimality_report import closed_loop, write_report
    from optcoord.io.problem_file import load_any
    from optcoord.jobs.optimality import run_optimality
    from optcoord.jobs.pi import write_pi
    from optcoord.model.game import GameProblem

    problem = load_any(args.file)
    learning = progress.bar(None, "policy iteration", unit="iteration")
    comparing = progress.bar(None, "comparing iterates", unit="iterate")

    def compared(done: int, total: int) -> None:
        learning.close()
        comparing.total = total
        comparing.update(done - comparing.n)

    with learning, comparing:
        result, comparison, ocp, x0 = run_optimality(
            problem,
            method=args.method,
            basis=args.basis,
            progress=compared,
            data=args.data,
            quadrature=args.quadrature,
            on_iteration=_iterations(learning),
        )
    what = "learning from the record" if args.data else "policy iteration"
    print(f"{what}: {result.status.upper()}: {result.message}")
    if comparison is None:
        game = isinstance(problem, GameProblem)
        write_pi(args.out, result, method=args.method, origin="", players=game)
        print(f"no iterates to compare; wrote {args.out}/pi.json")
        return EXIT_FAILS
    write_report(args.out, problem.source, result, comparison, closed_loop(ocp, result, x0))
    for v in (comparison.converged, comparison.monotone, comparison.nash_gap):
        print(("HOLDS: " if v.holds else "DOES NOT HOLD: ") + f"{v.condition}: {v.message}")
    print(f"wrote {args.out}/report.html, report.md, report.json")
    verdicts = comparison.converged.holds and comparison.nash_gap.holds
    return EXIT_HOLDS if result.success and verdicts else EXIT_FAILS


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
        for name in STUDIES:
            bar.set_postfix_str(name)
            summaries[name] = run_study(name, stage / name, quick=args.quick)
            bar.update(1)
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


def _check_gains(args: argparse.Namespace) -> int:
    from optcoord.io.problem_file import load_problem
    from optcoord.io.run_directory import read_run
    from optcoord.jobs.check_gains import check_run

    problem = load_problem(args.file)
    data = read_run(args.run_dir, problem.n_agents)
    consistency, gains, lyapunov = check_run(problem, data, theorem=args.theorem)
    holds = consistency.holds and gains.holds and lyapunov.holds
    if args.json:
        print(
            json.dumps(
                {
                    "holds": holds,
                    "consistency": consistency.to_dict(),
                    "gain_conditions": gains.to_dict(),
                    "lyapunov": lyapunov.to_dict(),
                },
                indent=2,
            )
        )
    else:
        for v in (consistency, gains, lyapunov):
            print(("HOLDS: " if v.holds else "VIOLATED: ") + f"{v.condition}: {v.message}")
    return EXIT_HOLDS if holds else EXIT_FAILS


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
