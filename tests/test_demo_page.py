"""The demo page in a real browser: headless Debian chromium (installed by .ci/run).

The page is served over HTTP from the demo's directory beside a small harness page that loads
it in a 1280-pixel-wide frame and reports, into its own DOM (printed by ``--dump-dom``):
every image (loaded, with a natural width), every link (its HTTP status) and the frame's
scroll width against its width.  Chromium's log on stderr carries every console message.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

WIDTH = 1280

HARNESS = """<!DOCTYPE html><html><body style="margin:0">
<iframe id="page" src="index.html" style="width:{WIDTH}px;height:900px;border:0"></iframe>
<script>
document.getElementById("page").addEventListener("load", async () => {
  const doc = document.getElementById("page").contentDocument;
  const out = {images: [], links: [],
               width: [doc.documentElement.scrollWidth, doc.documentElement.clientWidth]};
  for (const img of doc.images) {
    if (!img.complete) await new Promise(done => img.addEventListener("load", done));
    out.images.push([img.getAttribute("src").slice(0, 60), img.naturalWidth]);
  }
  for (const a of doc.querySelectorAll("a[href]")) {
    const href = a.getAttribute("href");
    if (href.startsWith("#")) {
      out.links.push([href, doc.getElementById(href.slice(1)) ? 200 : 404]);
    } else {
      const reply = await fetch(a.href, {method: "HEAD"}).catch(() => null);
      out.links.push([href, reply ? reply.status : 0]);
    }
  }
  const pre = document.createElement("pre");
  pre.id = "result";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script></body></html>""".replace("{WIDTH}", str(WIDTH))


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browsed(quick_demo, tmp_path_factory):
    browser = _chromium()
    if browser is None:
        if os.environ.get("OPTCOORD_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed (apt-get install chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    site = tmp_path_factory.mktemp("site")
    shutil.copytree(quick_demo, site, dirs_exist_ok=True)
    (site / "harness.html").write_text(HARNESS)
    handler = functools.partial(_Quiet, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        run = subprocess.run(
            [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--enable-logging=stderr",
                "--v=0",
                f"--window-size={WIDTH},900",
                "--virtual-time-budget=20000",
                "--dump-dom",
                f"http://127.0.0.1:{server.server_address[1]}/harness.html",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    finally:
        server.shutdown()
    found = re.search(r'<pre id="result">(.*?)</pre>', run.stdout, re.S)
    assert found, f"the harness reported nothing; chromium said: {run.stderr[-2000:]}"
    return json.loads(_unescape(found.group(1))), run.stderr


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


def _unescape(text: str) -> str:
    return (
        text.replace("&quot;", '"').replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")
    )


def test_every_image_of_the_demo_page_loads(browsed):
    result, _ = browsed
    assert len(result["images"]) >= 10  # the four union graphs and the studies' figures
    broken = [src for src, width in result["images"] if width <= 0]
    assert broken == []


def test_every_link_of_the_demo_page_resolves(browsed, quick_demo):
    result, _ = browsed
    reports = list(Path(quick_demo).glob("studies/**/report.html"))
    assert len(result["links"]) >= len(reports) + 13  # the contents, the reports, the files
    assert [link for link in result["links"] if link[1] != 200] == []


def test_the_demo_page_logs_nothing_to_the_console(browsed):
    _, log = browsed
    assert [line for line in log.splitlines() if ":CONSOLE" in line] == []


def test_the_demo_page_is_no_wider_than_the_window(browsed):
    result, _ = browsed
    scroll, client = result["width"]  # the client width is the frame's less a scroll bar
    assert WIDTH - 30 < client <= WIDTH and scroll <= client
