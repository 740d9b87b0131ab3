"""The result files written and read in one module each: pi.json (optcoord.io.pi_json), the
optimality report (optcoord.io.optimality_report) and the campaign's rows
(optcoord.campaign.rows) - what a writer puts is what its reader gives back, and a damaged
file is a SpecError naming the file and the key."""

import json
import math

import pytest

from optcoord.cli import main
from optcoord.errors import SpecError
from tests.test_cli_pi import CONVERSE

INITIAL = CONVERSE.replace('policy = ["-3*x2"]', 'policy = ["-3*x2"]\ninitial = [0.5, -0.2]')


def test_pi_json_read_back_is_the_document_written(tmp_path, capsys):
    from optcoord.io.pi_json import read_pi_json

    path = tmp_path / "converse.toml"
    path.write_text(CONVERSE)
    assert main(["pi", str(path), "--out", str(tmp_path / "pi")]) == 0
    document = read_pi_json(tmp_path / "pi")
    assert document == json.loads((tmp_path / "pi" / "pi.json").read_text())
    assert document["status"] == "converged" and document["agents"][0]["theta"]
    damaged = dict(document)
    del damaged["agents"][0]["basis"]
    (tmp_path / "bad.json").write_text(json.dumps(damaged))
    with pytest.raises(SpecError, match=r"bad.json: agents\[0\].basis: missing"):
        read_pi_json(tmp_path / "bad.json")
    del damaged["history"]
    (tmp_path / "bad.json").write_text(json.dumps(damaged))
    with pytest.raises(SpecError, match=r"bad.json: history: missing"):
        read_pi_json(tmp_path / "bad.json")


def test_the_optimality_report_read_back_has_every_key(tmp_path, capsys):
    from optcoord.io.optimality_report import KEYS, read_report

    path = tmp_path / "converse.toml"
    path.write_text(INITIAL)
    main(["optimality", str(path), "--out", str(tmp_path / "report")])
    report = read_report(tmp_path / "report")
    assert set(KEYS) <= set(report) and report["problem"] == str(path)
    assert report["iterations"] and report["nash_gap"]["condition"]
    (tmp_path / "report" / "report.json").write_text(json.dumps({"problem": "x"}))
    with pytest.raises(SpecError, match=r"report.json: status: missing"):
        read_report(tmp_path / "report")


def test_campaign_rows_written_in_parts_are_read_back_whole(tmp_path):
    from optcoord.campaign.rows import COLUMNS, PartWriter, error_row, read_results

    (tmp_path / "results").mkdir()
    writer = PartWriter(tmp_path)
    first = error_row("k1", 3, "theorem1", "synth_gains", "RuntimeError: worker lost")
    second = {**first, "key": "k2", "status": "optimal", "holds": True, "margin": 0.25}
    writer.add(first)
    writer.flush()
    writer.add(second)
    writer.flush()
    assert len(list((tmp_path / "results").glob("part-*.parquet"))) == 2
    table = read_results(tmp_path).to_pylist()
    assert [r["key"] for r in sorted(table, key=lambda r: r["key"])] == ["k1", "k2"]
    back = {r["key"]: r for r in table}
    assert list(back["k1"]) == list(COLUMNS)
    assert back["k1"]["message"] == "RuntimeError: worker lost" and back["k1"]["holds"] is False
    assert math.isnan(back["k1"]["margin"]) and back["k2"]["margin"] == 0.25
