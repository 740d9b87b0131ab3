"""docs/getting-started.md runs as written: its problem files are written from its TOML blocks
(each named by its first comment), and each command of its console blocks prints the lines the
page shows (a line ending in ``...`` is a prefix)."""

import re
import shlex
from pathlib import Path

from optcoord.cli import main

PAGE = (Path(__file__).parents[1] / "docs" / "getting-started.md").read_text()


def _files() -> dict[str, str]:
    blocks = re.findall(r"```toml\n(.*?)```", PAGE, re.S)
    return {re.match(r"# (\S+\.toml):", b).group(1): b for b in blocks}


def _commands() -> list[tuple[str, list[str]]]:
    steps = []
    for block in re.findall(r"```console\n(.*?)```", PAGE, re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                steps.append((line[2:], []))
            else:
                steps[-1][1].append(line)
    return steps


def test_the_page_has_its_files_and_commands():
    assert set(_files()) == {"fleet.toml", "team.toml"}
    assert len(_commands()) >= 7


def test_every_command_of_the_page_prints_what_the_page_shows(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name, text in _files().items():
        (tmp_path / name).write_text(text)
    for command, shown in _commands():
        argv = shlex.split(command)
        assert argv[0] == "optcoord"
        assert main(argv[1:]) in (0, 1), command  # 1: a condition the page says fails
        printed = capsys.readouterr().out.splitlines()
        for k, expected in enumerate(shown):
            got = printed[k]
            if expected.endswith("..."):
                assert got.startswith(expected[:-3].rstrip()), (command, got)
            else:
                assert got == expected, (command, got)
