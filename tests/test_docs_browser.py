"""The built documentation site, opened in headless Chromium: images load, no console error, no
broken internal link, and a screenshot of each page checked is kept in the build directory
(``docs/_build/html/_screenshots/``).

Needs the site built first (``python -m sphinx -W -b html docs docs/_build/html``; ``.ci/run``
builds it before the tests) and Debian's ``chromium``. Locally a missing build or browser skips
with the reason. Under CI (``CI=true``) a missing build fails (``.ci/run`` builds the site first),
and so does a missing browser where ``.ci/run`` installed one (it then sets
``VNSIM_DOCS_BROWSER=required``).

The browser is driven over the Chrome DevTools Protocol (tornado's websocket client, which the
docs extra brings with Jupyter): console messages of level error, uncaught exceptions and failed
loads are collected while the page loads. Resources from outside the build (the MathJax script,
from its CDN) are reported, not failed on: CI machines reach no CDN.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import shutil
import subprocess
import time
import urllib.request
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars"]
PAGES = ["index.html", "tutorials/states.html"]
IN_CI = os.environ.get("CI") == "true"
BROWSER_REQUIRED = os.environ.get("VNSIM_DOCS_BROWSER") == "required"


def _need(ok: bool, reason: str, required: bool = IN_CI):
    if not ok:
        (pytest.fail if required else pytest.skip)(reason)


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "a" and a.get("href"):
            self.refs.append(("a", a["href"]))
        if tag in ("img", "script") and a.get("src"):
            self.refs.append((tag, a["src"]))
        if tag == "link" and a.get("href") and a.get("rel") and "stylesheet" in a["rel"]:
            self.refs.append(("link", a["href"]))


def _parse(page: Path) -> _Links:
    p = _Links()
    p.feed(page.read_text(encoding="utf-8"))
    return p


def test_no_broken_internal_link_or_image_in_the_built_site():
    _need((SITE / "index.html").is_file(), f"the site is not built: python -m sphinx -W -b html docs {SITE}")
    pages = sorted(SITE.rglob("*.html"))
    ids = {}
    broken = []
    for page in pages:
        for kind, ref in _parse(page).refs:
            u = urlsplit(ref)
            if u.scheme or ref.startswith("//") or ref.startswith("mailto:"):
                continue  # outside the site
            target = (page.parent / unquote(u.path)).resolve() if u.path else page
            if not target.is_file():
                broken.append(f"{page.relative_to(SITE)}: {kind} {ref}")
            elif u.fragment and target.suffix == ".html":
                if target not in ids:
                    ids[target] = _parse(target).ids
                if u.fragment not in ids[target]:
                    broken.append(f"{page.relative_to(SITE)}: {kind} {ref} (no id {u.fragment!r})")
    assert not broken, "\n".join(broken)


def _devtools(proc, timeout=30.0) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = proc.stderr.readline()
        m = re.search(r"DevTools listening on (ws://\S+)", line)
        if m:
            return m.group(1)
        if not line and proc.poll() is not None:
            break
    raise RuntimeError("chromium did not start its DevTools endpoint")


async def _visit(ws_url: str, url: str, shot: Path) -> dict:
    from tornado.websocket import websocket_connect

    port = urlsplit(ws_url).port
    targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10).read())
    page_ws = next(t["webSocketDebuggerUrl"] for t in targets if t["type"] == "page")
    conn = await websocket_connect(page_ws, max_message_size=64 << 20)
    events, replies, counter = [], {}, [0]

    async def call(method, **params):
        counter[0] += 1
        mid = counter[0]
        await conn.write_message(json.dumps({"id": mid, "method": method, "params": params}))
        while mid not in replies:
            msg = json.loads(await asyncio.wait_for(conn.read_message(), 60))
            (replies.__setitem__(msg["id"], msg) if "id" in msg else events.append(msg))
        return replies.pop(mid)

    async def until(method, timeout=60.0):
        t0 = time.monotonic()
        while not any(e["method"] == method for e in events):
            if time.monotonic() - t0 > timeout:
                raise TimeoutError(method)
            msg = json.loads(await asyncio.wait_for(conn.read_message(), timeout))
            (replies.__setitem__(msg["id"], msg) if "id" in msg else events.append(msg))

    for domain in ("Page", "Runtime", "Log", "Network"):
        await call(f"{domain}.enable")
    await call("Emulation.setDeviceMetricsOverride", width=1280, height=1600, deviceScaleFactor=1, mobile=False)
    await call("Page.navigate", url=url)
    await until("Page.loadEventFired")
    await asyncio.sleep(1.0)  # images decoded, late scripts run
    check = await call("Runtime.evaluate", returnByValue=True, expression="""
        ({images: [...document.images].map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0]),
          title: document.title, text: document.body.innerText.length})""")
    png = await call("Page.captureScreenshot", format="png")
    shot.parent.mkdir(parents=True, exist_ok=True)
    shot.write_bytes(base64.b64decode(png["result"]["data"]))
    conn.close()
    return {"check": check["result"]["result"]["value"], "events": events}


def _problems(events: list) -> tuple[list, list]:
    """(failures, notes): errors of the site itself, and failed loads from outside it."""
    failures, notes = [], []
    for e in events:
        m, p = e["method"], e.get("params", {})
        if m == "Runtime.exceptionThrown":
            failures.append(f"exception: {p['exceptionDetails'].get('text')} "
                            f"{p['exceptionDetails'].get('exception', {}).get('description', '')}")
        elif m == "Runtime.consoleAPICalled" and p.get("type") == "error":
            failures.append("console.error: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
        elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
            where = p["entry"].get("url", "")
            (failures if where.startswith("file:") or not where else notes).append(
                f"{p['entry']['source']}: {p['entry']['text']} {where}")
        elif m == "Network.loadingFailed":
            notes.append(f"load failed: {p.get('errorText')} ({p.get('type')})")
    return failures, notes


@pytest.mark.parametrize("page", PAGES)
def test_the_built_site_in_headless_chromium(page, tmp_path):
    _need((SITE / page).is_file(), f"the site is not built: python -m sphinx -W -b html docs {SITE}")
    _need(CHROMIUM is not None, "no chromium on PATH (Debian: apt-get install chromium)", BROWSER_REQUIRED)
    proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--remote-debugging-port=0",
                             "about:blank"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        ws = _devtools(proc)
        shot = SITE / "_screenshots" / (page.replace("/", "-").replace(".html", ".png"))
        got = asyncio.run(_visit(ws, (SITE / page).as_uri(), shot))
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    check = got["check"]
    assert check["text"] > 500, check  # the page rendered its content
    assert check["images"], "no image on the page"
    missing = [src for src, ok in check["images"] if not ok]
    assert not missing, f"images that did not load: {missing}"
    failures, notes = _problems(got["events"])
    assert not failures, "\n".join(failures + ["notes (outside the site):"] + notes)
    assert shot.stat().st_size > 10_000, shot
    print(f"screenshot: {shot}; outside the site: {notes or 'nothing failed'}")
