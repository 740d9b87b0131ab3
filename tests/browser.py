"""A page in a real browser: headless Debian chromium (installed by .ci/run).

The page's directory is served over HTTP beside a small harness page that loads it in a
1280-pixel-wide frame and reports, into its own DOM (printed by ``--dump-dom``): every image
(loaded, with a natural width), every link (its HTTP status), the frame's scroll width against
its width, the number of formulas MathJax rendered (after its typesetting finished), and every
number in the page's text printed with more than 6 significant digits (outside ``code``,
``pre`` and tables of class ``raw``).  Chromium's log on stderr carries every console message.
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
from typing import Any

import pytest

WIDTH = 1280

HARNESS = """<!DOCTYPE html><html><body style="margin:0">
<iframe id="page" src="{PAGE}" style="width:{WIDTH}px;height:900px;border:0"></iframe>
<script>
function longNumbers(doc) {
  const found = [];
  const walker = doc.createTreeWalker(doc.body, NodeFilter.SHOW_TEXT);
  while (walker.nextNode()) {
    const node = walker.currentNode;
    if (node.parentElement.closest("code, pre, table.raw, script, style")) continue;
    for (const m of node.textContent.matchAll(/\\d*\\.\\d+(?:e[-+]?\\d+)?/gi)) {
      const digits = m[0].split(/e/i)[0].replace(".", "").replace(/^0+/, "");
      if (digits.length > 6) found.push(m[0]);
    }
  }
  return found;
}
document.getElementById("page").addEventListener("load", async () => {
  const frame = document.getElementById("page");
  const doc = frame.contentDocument, win = frame.contentWindow;
  if (win.MathJax && win.MathJax.startup) await win.MathJax.startup.promise;
  const out = {images: [], links: [], long_numbers: longNumbers(doc),
               maths: doc.querySelectorAll("mjx-container").length,
               width: [doc.documentElement.scrollWidth, doc.documentElement.clientWidth]};
  for (const img of doc.images) {
    if (!img.complete) await new Promise(done => img.addEventListener("load", done));
    out.images.push([img.getAttribute("src").slice(0, 60), img.naturalWidth]);
  }
  for (const a of doc.querySelectorAll("a[href]")) {
    const href = a.getAttribute("href");
    if (href.startsWith("#")) {
      out.links.push([href, href === "#" || doc.getElementById(href.slice(1)) ? 200 : 404]);
    } else if (/^(https?:|mailto:)/.test(href)) {
      continue;  // the site must work offline: only its own links are followed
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
</script></body></html>"""


def chromium() -> str:
    """The browser's path; the test fails in CI (OPTCOORD_REQUIRE_BROWSER) and is skipped with
    the reason elsewhere when it is missing."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("OPTCOORD_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed (apt-get install chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    return browser


def browse(site: Path, page: str, *, screenshot: Path | None = None) -> tuple[dict[str, Any], str]:
    """Load ``site/page`` through the harness; returns its report and chromium's log.  With
    ``screenshot``, the page alone is also captured at 1280 pixels into that PNG."""
    browser = chromium()
    harness = f"_harness_{re.sub(r'[^A-Za-z0-9]', '_', page)}.html"
    (site / harness).write_text(HARNESS.replace("{WIDTH}", str(WIDTH)).replace("{PAGE}", page))
    handler = functools.partial(_Quiet, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-logging=stderr",
        "--v=0",
        f"--window-size={WIDTH},900",
        "--virtual-time-budget=20000",
    ]
    try:
        run = subprocess.run(
            [browser, *flags, "--dump-dom", f"{base}/{harness}"],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        if screenshot is not None:
            subprocess.run(
                [browser, *flags, f"--screenshot={screenshot}", f"{base}/{page}"],
                capture_output=True,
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


def console_lines(log: str, *, allowed: tuple[str, ...] = ()) -> list[str]:
    """The page's console messages in chromium's log, but those containing an ``allowed``
    text."""
    return [
        line
        for line in log.splitlines()
        if ":CONSOLE" in line and not any(text in line for text in allowed)
    ]
