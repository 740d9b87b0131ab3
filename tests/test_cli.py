import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from optcoord.cli import main
from optcoord.io.examples import example_path

EXAMPLES = {
    "report_sequence_7.toml": 0,
    "report_sequence_5.toml": 0,
    "report_sequence_5_sub_0_2.toml": 0,
    "report_sequence_5_sub_1.toml": 1,
}


@pytest.mark.parametrize(("name", "status"), sorted(EXAMPLES.items()))
def test_check_completeness_exit_status_and_json(name, status, capsys):
    assert main(["check", "completeness", str(example_path(name)), "--json"]) == status
    out = json.loads(capsys.readouterr().out)
    assert out["holds"] is (status == 0)
    if status == 1:
        assert out["first_failing_window"] == {"start": 0, "matrices": [0]}
        assert out["counterexample"]["groups"] == [[2], [1]]
    else:
        assert out["witness"]["windows"][0]["tree"]


def test_window_option_overrides_and_reports_the_failing_window(capsys):
    path = str(example_path("report_sequence_7.toml"))
    assert main(["check", "completeness", path, "--window", "3", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["first_failing_window"]["matrices"] == [3, 0, 1]
    assert main(["check", "completeness", path, "--window", "4"]) == 0
    assert "HOLDS" in capsys.readouterr().out


BAD_FILES = {
    "nonbinary.toml": ("[network]\nmatrices = [[[1, 2], [0, 1]]]\n", "network.matrices[0][0][1]"),
    "diagonal.toml": ("[network]\nmatrices = [[[1, 0], [0, 0]]]\n", "network.matrices[0][1][1]"),
    "shape.toml": ("[network]\nmatrices = [[[1, 0, 0], [0, 1, 0]]]\n", "network.matrices[0]"),
    "nan.toml": ("[network]\nmatrices = [[[1, nan], [0, 1]]]\n", "network.matrices[0][0][1]"),
    "negative.toml": ("[network]\nmatrices = [[[1]]]\ndwell = -0.5\n", "network.dwell"),
    "delay.toml": ("[network]\nmatrices = [[[1]]]\ndelay = -1\n", "network.delay"),
    "unknown.toml": ("[network]\nmatrices = [[[1]]]\nmatrix = 1\n", "network.matrix"),
    "syntax.toml": ("[network\n", ""),
    "import.toml": (
        "[network]\nmatrices = [[[1]]]\n[leader_signal]\n"
        "x0 = [\"__import__('os').system('touch PWNED')\"]\n",
        "leader_signal.x0[0]",
    ),
    "attribute.toml": (
        '[network]\nmatrices = [[[1]]]\n[leader_signal]\nx0 = ["t.real"]\n',
        "leader_signal.x0[0]",
    ),
    "lambda.toml": (
        '[network]\nmatrices = [[[1]]]\n[leader_signal]\nx0 = ["(lambda: 1)()"]\n',
        "leader_signal.x0[0]",
    ),
    "window.toml": ("[network]\nmatrices = [[[1]]]\nwindow = 3\n", "network.window"),
    "bad.json": ('{"network": {"matrices": [[[1, 0], [0, 1]]], "dwell": "fast"}}', "network.dwell"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_files_exit_2_with_one_line_naming_file_and_key(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text, key = BAD_FILES[name]
    path = tmp_path / name
    path.write_text(text)
    assert main(["check", "completeness", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert str(path) in lines[0] and key in lines[0]
    assert "Traceback" not in captured.err
    assert not (tmp_path / "PWNED").exists()


def test_window_longer_than_finite_sequence_is_unusable(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text("[network]\nmatrices = [[[1]]]\n")
    assert main(["check", "completeness", str(path), "--window", "2"]) == 2
    assert "--window" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["check"],
        ["check", "completeness"],
        ["frobnicate"],
        ["check", "completeness", "f.toml", "--window", "-1"],
    ],
)
def test_usage_errors_exit_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_console_script_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[network]\nmatrices = [[[1, 0], [1, 1]], [[1]]]\n")
    exe = Path(sys.executable).with_name("optcoord")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "optcoord.cli"]
    result = subprocess.run(
        [*command, "check", "completeness", str(bad)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "network.matrices[1]" in result.stderr


def test_demo_writes_a_page_that_agrees_with_the_report(quick_demo):
    out = quick_demo
    page = (out / "index.html").read_text()
    assert page.count("data:image/png;base64,") == 4  # the four union graphs, embedded
    summary = json.loads((out / "demo.json").read_text())
    assert summary["all_agree_with_report"] is True
    assert [c["holds"] for c in summary["cases"]] == [True, True, True, False]
    # the studies' figures sit beside the page and every one it links exists
    linked = re.findall(r'src="(studies/[^"]+\.png)"', page)
    assert len(linked) >= 6 and all((out / p).is_file() for p in linked)
    from studies import STUDIES

    assert set(summary["studies"]) == set(STUDIES)
    # the sentence covers every study: each declares claims, and each claim agrees
    claims = [c for st in summary["studies"].values() for c in st["claims"]]
    assert all(st["claims"] for st in summary["studies"].values())
    tally = summary["tally"]
    assert tally["cases"] == 4 and tally["studies"] == len(STUDIES)
    assert tally["claims"] == len(claims) and tally["disagreeing"] == []
    assert tally["claims_declared_not_reproduced"] == sum(not c["expected"] for c in claims)
    assert (
        f"the 4 completeness cases and the {len(claims)} claims of the {len(STUDIES)} studies"
        in page
    )
    # one table per study beside the report's statements, a sentence per declared failure
    # and per note, every written report linked, and no JSON pasted into the page
    assert page.count('<table class="claims">') == len(STUDIES)
    declared = [c for c in claims if not c["expected"]]
    assert page.count('class="why"') == len(declared)
    assert page.count('class="note"') == sum(bool(c.get("note")) for c in claims) > 0
    for report in out.glob("studies/**/report.html"):
        assert f'href="{report.relative_to(out).as_posix()}"' in page
    assert "<pre>{" not in page and '"claims":' not in page


def _parsers(parser, path=("optcoord",)):
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_flag_of_every_command_has_a_help_line_and_its_default():
    """Read from the parsers themselves: a flag without help, or with a default the help page
    does not show (a None default the text does not explain), is listed."""
    import argparse

    from optcoord.cli_parser import build_parser

    missing, seen = [], 0
    for path, parser in _parsers(build_parser()):
        page = parser.format_help()
        for action in parser._actions:
            if not action.option_strings or isinstance(
                action, argparse._HelpAction | argparse._VersionAction
            ):
                continue
            seen += 1
            flag, text = action.option_strings[-1], (action.help or "").strip()
            flagged = isinstance(action, argparse._StoreTrueAction | argparse._AppendAction)
            shown = action.default not in (None, False, [], argparse.SUPPRESS)
            if not text:
                missing.append(f"{' '.join(path)} {flag}: no help")
            elif (
                shown
                and "default" not in text
                and f"default: {action.default}" not in " ".join(page.split())
            ):
                missing.append(f"{' '.join(path)} {flag}: default {action.default} not shown")
            elif not (action.required or flagged or shown or "default" in text):
                missing.append(f"{' '.join(path)} {flag}: the default is not said")
    assert seen > 60 and missing == []
