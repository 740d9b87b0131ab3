import json

import pytest

from optcoord.io.staged_output import MANIFEST
from studies import STUDIES, claim_lines, claims_agree

# The studies run once, at quick size, inside `optcoord demo --quick` (the session fixture
# quick_demo of conftest.py); each test here reads one study's summary.json and files.


def studied(demo, name):
    """The summary the study wrote inside the demo, and its folder."""
    folder = demo / "studies" / name
    return json.loads((folder / "summary.json").read_text()), folder


def test_example_1_outcomes(quick_demo):
    summary, folder = studied(quick_demo, "example1")
    assert claims_agree(summary), claim_lines(summary)
    standard, theorem = summary["runs"]["standard"], summary["runs"]["balanced"]
    assert standard["spread_min_second_half"] == pytest.approx(0.01, abs=1e-12)
    assert not standard["lyapunov_holds"] and not standard["gain_conditions_hold"]
    assert theorem["spread_end"] < 1e-3 * 0.11
    assert theorem["gain_conditions_hold"] and theorem["lyapunov_holds"]
    assert summary["runs"]["report"]["gain_conditions_hold"]
    files = {p.name for p in folder.iterdir()}
    assert files == {"fig1_standard.png", "fig2_theorem1.png", "summary.json", MANIFEST}


def test_delay_study_theorem_2_gains_reach_consensus(quick_demo):
    summary, folder = studied(quick_demo, "delay_consensus")
    assert claims_agree(summary), claim_lines(summary)
    for runs in summary["cases"].values():
        t2 = runs["Theorem 2 gains"]
        assert t2["gain_conditions_hold"] and t2["lyapunov_holds"]
        assert t2["spread_end"] < 1e-2 * t2["spread_initial"]
    assert json.loads((folder / "summary.json").read_text())["cases"]


def test_four_robots(quick_demo):
    summary, _ = studied(quick_demo, "four_robots")
    assert claims_agree(summary), claim_lines(summary)
    assert summary["sequence_complete"]
    theorem = summary["runs"]["sign control, Theorem 1 gains (balanced)"]
    assert theorem["consensus_time_s"] is not None and theorem["extremes_monotone"]
    assert (
        summary["runs"]["sign control, Theorem 1 gains (balanced, ties not excluded)"][
            "consensus_time_s"
        ]
        is None
    )  # the stall that exclude_ties removes
    assert max(summary["square_corners"]["spread_end"]) == pytest.approx(2.0)


def test_every_study_is_registered():
    expected = {
        "example1",
        "delay_consensus",
        "four_robots",
        "mpi_linear",
        "mpi_nonlinear",
        "qlearning",
        "adaptive_tracking",
        "formation_shapes",
        "formation_observers",
        "coverage_full",
        "coverage_limited",
        "recorded_data",
        "campaign_standard_vs_theorem",
    }
    assert set(STUDIES) == expected


def test_recorded_data_study(quick_demo):
    """Noise-free records give care's value (< 1e-6); under noise the default estimator is
    within its error estimate and far closer than plain least squares, and no run of either is
    `converged` with an error above the tolerance (1e-3); output-error identification gives
    care's value from a noise-free record and stays within its estimate under noise."""
    summary, folder = studied(quick_demo, "recorded_data")
    assert claims_agree(summary) and (folder / "recorded_data.png").stat().st_size > 1000
    cells = [(r, r["plain"]) for r in summary["runs"]]
    cells += [(r["new"] | {"sigma": r["sigma"]}, r["plain"]) for r in summary["three_state_runs"]]
    for new, plain in cells:
        for cell in (new, plain):
            assert cell["status"] != "converged" or cell["relative_error"] < 1e-3
        if new["sigma"] == 0.0:
            assert new["status"] == "converged" and new["relative_error"] < 1e-6
        elif new["status"] != "excitation_lost":
            assert new["relative_error"] <= new["error_estimate"]
            assert new["relative_error"] < 0.1 * plain["relative_error"]
    for row in summary["three_state_runs"]:
        identified = row["identified"]
        if row["sigma"] == 0.0:
            assert identified["status"] == "converged" and identified["relative_error"] < 1e-6
        else:
            assert identified["relative_error"] <= identified["error_estimate"]


def test_mpi_linear_reports(quick_demo):
    summary, folder = studied(quick_demo, "mpi_linear")
    assert claims_agree(summary), claim_lines(summary)
    full = summary["cases"]["quadratic_full_information"]
    assert max(abs(g) for g in full["final_gaps"]) < 1e-6  # full information: Nash, no gap
    assert all(g is not None and g > -1e-9 for g in summary["cases"]["report"]["final_gaps"])
    shown = set()
    for name in summary["cases"]:
        data = json.loads((folder / name / "report.json").read_text())
        page = (folder / name / "report.html").read_text()
        # a failed verdict reads like a failure: the page says what it means
        assert ("could lower its cost" in page) == (not data["nash_gap"]["holds"]), name
        assert ("weights still changed" in page) == (not data["converged"]["holds"]), name
        for row in data["iterations"][-1]["agents"]:  # the HTML shows the JSON's numbers
            assert f"{row['gap']:.3g}" in page and f"{row['claimed']:.6g}" in page
            for reference in ("riccati_best_response", "nash_value", "actual"):
                if row.get(reference) is not None:
                    assert f"{row[reference]:.6g}" in page, (name, reference)
                    shown.add(reference)
    assert shown == {"riccati_best_response", "nash_value", "actual"}  # linear agents
    assert (folder / "summary.json").exists()


def test_qlearning_study(quick_demo):
    summary, _ = studied(quick_demo, "qlearning")
    assert claims_agree(summary), claim_lines(summary)
    assert summary["report_q_td"]["status"] == "diverged"
    assert summary["quadratic_q_batch"]["spread_after_rollout"] < 1e-3
    assert summary["dare_reference_single_agent"]["relative_error"] < 1e-9


def test_adaptive_study(quick_demo):
    summary, _ = studied(quick_demo, "adaptive_tracking")
    assert claims_agree(summary), claim_lines(summary)
    assert summary["conditions"]["holds"] and summary["identity_N3"]
    assert summary["lyapunov_nonincreasing"]["holds"]
    assert summary["max_tracking_error_last_10s"] < 0.1 * summary["max_tracking_error_initial"]


def test_coverage_study(quick_demo):
    summary, _ = studied(quick_demo, "coverage_full")
    assert claims_agree(summary), claim_lines(summary)
    limited, _ = studied(quick_demo, "coverage_limited")
    assert claims_agree(limited), claim_lines(limited)
    summary.update(limited)
    five = summary["five_full_communication"]
    assert five["status"] == "converged"
    assert five["cost_nonincreasing"]["holds"] and five["centroidal"]["holds"]
    ring = summary["ten_limited_range"]["initial_topology"]
    assert all(ring[i][(i + 1) % 10] == 1 for i in range(10))  # contains C(0)
    assert summary["ten_limited_range"]["status"] == "max_steps"  # as its claim declares


def test_formation_shapes_study(quick_demo):
    summary, _ = studied(quick_demo, "formation_shapes")
    assert claims_agree(summary), claim_lines(summary)
    assert summary["status"] == "completed"
    assert max(summary["formation_error_at_end"].values()) < 1e-9
    assert summary["formation_error_initial"] > 0.5


def test_formation_observers_study(quick_demo):
    summary, _ = studied(quick_demo, "formation_observers")
    assert claims_agree(summary), claim_lines(summary)
    for v in summary["variants"].values():
        assert v["status"] == "completed"  # the headings stay clear of pi/2 in every variant
        assert v["instants_violating_12_13"] > 0  # sequence (8) leaves robots without links
    tree = summary["variants"]["tree gains, margin 4, plain chained form"]
    assert tree["observer_error_last_10s"] < 0.5


def test_mpi_nonlinear_claims(quick_demo):
    summary, _ = studied(quick_demo, "mpi_nonlinear")
    assert claims_agree(summary), claim_lines(summary)
    assert [c["reproduced"] for c in summary["claims"]] == [True, True]


def _fake_study(out_dir, *, quick=False):
    from studies._common import Claim, save_study

    summary = {"quick": quick}
    reproduced = FAKE["reproduced"]
    claim = Claim("a thing the report states", "report Sec. 0", reproduced, "measured 1.0")
    save_study(out_dir, {}, summary, [claim])
    return summary


FAKE = {"reproduced": True}


@pytest.mark.parametrize(("reproduced", "status"), [(True, 0), (False, 1)])
def test_study_exits_1_when_a_claim_disagrees(tmp_path, monkeypatch, capsys, reproduced, status):
    from optcoord.cli import main

    monkeypatch.setitem(STUDIES, "example1", "test_studies:_fake_study")
    monkeypatch.setitem(FAKE, "reproduced", reproduced)
    assert main(["study", "example1", "--out", str(tmp_path / "s")]) == status
    out = capsys.readouterr().out
    head = "REPRODUCED: " if reproduced else "NOT REPRODUCED (unexpected): "
    assert head + "a thing the report states [report Sec. 0]: measured 1.0" in out
    saved = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert saved["claims"][0]["agrees"] is reproduced


def test_a_claim_agrees_with_its_declaration_in_both_directions():
    from studies._common import Claim

    assert Claim("s", "src", True, "m").agrees
    assert not Claim("s", "src", False, "m").agrees
    assert Claim("s", "src", False, "m", expected=False, why="w").agrees
    assert not Claim("s", "src", True, "m", expected=False, why="w").agrees
    assert not claims_agree({"claims": []}) and not claims_agree({})
    with pytest.raises(ValueError, match="at least one claim"):
        from studies._common import save_study

        save_study("unused", {}, {}, [])


def test_campaign_standard_vs_theorem_study(quick_demo):
    """Quick size: Theorem 1/2 gains reach consensus on every draw (the claim
    agrees); the summary carries both campaigns with their Wilson intervals."""
    summary, folder = studied(quick_demo, "campaign_standard_vs_theorem")
    assert all(c["count"] == 0 for c in summary["theorem_no_consensus"])
    assert [len(c["methods"]) for c in summary["campaigns"]] == [2, 2]
    claims = json.loads((folder / "summary.json").read_text())["claims"]
    assert claims[0]["agrees"] and (folder / "campaign.png").is_file()
