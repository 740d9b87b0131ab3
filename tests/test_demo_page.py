"""The three pages a person reads, in a real browser (tests/browser.py): the demo page, an
optimality report and a campaign summary.  Each: every image loads, every link resolves,
nothing on the console, no horizontal overflow at 1280 pixels, and no number printed with more
than 6 significant digits outside code and tables of raw data.

``OPTCOORD_SCREENSHOTS=DIR`` also saves each page's screenshot (1280 pixels) into DIR.
"""

from __future__ import annotations

import os
import shutil
import tomllib
from pathlib import Path

import pytest
from browser import WIDTH, browse, console_lines

PAGES = {
    "demo": "index.html",
    "optimality report": "studies/mpi_linear/report/report.html",
    "campaign summary": "campaign/summary.html",
}


@pytest.fixture(scope="module")
def site(quick_demo, tmp_path_factory):
    """The quick demo's directory, with a campaign run beside it (the shipped example at 8
    seeds, in-process) and its summary."""
    from optcoord.campaign.engine import run_campaign
    from optcoord.campaign.rows import read_results
    from optcoord.campaign.spec import campaign_from_dict
    from optcoord.campaign.summary import write_summary
    from optcoord.io.examples import example_path

    root = tmp_path_factory.mktemp("site")
    shutil.copytree(quick_demo, root, dirs_exist_ok=True)
    path = example_path("campaign_small.toml")
    data = tomllib.loads(Path(path).read_text())
    data["campaign"]["seeds"] = 8
    campaign = campaign_from_dict(data, source=str(path))
    run_campaign(campaign, root / "campaign", scheduler="synchronous")
    write_summary(campaign, read_results(root / "campaign"), root / "campaign")
    return root


@pytest.fixture(scope="module", params=list(PAGES), ids=list(PAGES))
def browsed(site, request):
    shots = os.environ.get("OPTCOORD_SCREENSHOTS")
    shot = None
    if shots:
        Path(shots).mkdir(parents=True, exist_ok=True)
        shot = Path(shots) / f"{request.param.replace(' ', '_')}.png"
    result, log = browse(site, PAGES[request.param], screenshot=shot)
    return request.param, result, log


def test_every_image_loads(browsed):
    name, result, _ = browsed
    least = {"demo": 10, "optimality report": 4, "campaign summary": 3}[name]
    assert len(result["images"]) >= least  # the union graphs and figures; the report's four
    assert [src for src, width in result["images"] if width <= 0] == []


def test_every_link_resolves(browsed, site):
    name, result, _ = browsed
    if name == "demo":
        reports = list(Path(site).glob("studies/**/report.html"))
        assert len(result["links"]) >= len(reports) + 13  # the contents, reports, files
    else:
        assert len(result["links"]) >= 3  # the table of contents
    assert [link for link in result["links"] if link[1] != 200] == []


def test_nothing_is_logged_to_the_console(browsed):
    _, _, log = browsed
    assert console_lines(log) == []


def test_the_page_is_no_wider_than_the_window(browsed):
    _, result, _ = browsed
    scroll, client = result["width"]  # the client width is the frame's less a scroll bar
    assert WIDTH - 30 < client <= WIDTH and scroll <= client


def test_no_number_has_more_than_6_significant_digits(browsed):
    _, result, _ = browsed
    assert result["long_numbers"] == []
