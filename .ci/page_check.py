#!/usr/bin/env python3
"""Renders a run's index.html in headless Chromium and checks it (Python 3.11 stdlib only).

    python3 .ci/page_check.py RUN_DIR

RUN_DIR is a `softilc run` output folder (summary.json, index.html, figures/). Checks:
- the screenshot (1200x3000) is a real PNG of that size, over 20 KB, with many colours;
- the page fits a 1200 px wide window: the document is no wider than the viewport (its
  scrollWidth, measured by a script added to a copy of the page, at most 1200 px), so that no
  table or line runs off the page; a self-test first requires a 2000 px wide page to fail it;
- the DOM Chromium built holds the scenario's name, one <figure id="figure-STEM"> with an
  <svg> inside for every figures/STEM.svg, one table per controller with one row per
  iteration of summary.json, the PD baseline section and every error message;
- the page asked for nothing outside itself: no element names an external resource (an
  attribute src/href/... with a scheme or starting with //, or <script>, <link>, <img>, <iframe>,
  <object>, <embed>), and Chromium's net log, with every host unresolvable and a dead proxy,
  shows no request made on behalf of the page (Chromium's own background requests, which
  carry no initiator origin, are counted and ignored). A self-test first renders a page with
  one external image and requires this check to see it.
Exits non-zero with a message on the first failure; never skips.
"""

import html.parser
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

WINDOW = (1200, 3000)
MIN_PNG_BYTES = 20_000
MIN_COLOURS = 16
RESOURCE_ATTRS = {"src", "href", "xlink:href", "srcset", "poster", "data", "action", "formaction"}
RESOURCE_TAGS = {"script", "link", "img", "iframe", "object", "embed", "video", "audio", "source"}


def fail(message):
    print(f"page check FAILED: {message}", file=sys.stderr)
    sys.exit(1)


def chromium_binary():
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    fail("chromium is not installed (apt-get install -y chromium)")


def chromium(page, *args, netlog):
    """Runs headless Chromium on `page` with `args`; returns its stdout."""
    profile = tempfile.mkdtemp(prefix="page-check-profile-")
    cmd = [
        chromium_binary(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        f"--user-data-dir={profile}",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--no-first-run",
        "--hide-scrollbars",
        # Any request would fail here, and still be in the net log.
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--proxy-server=127.0.0.1:9",
        f"--log-net-log={netlog}",
        "--net-log-capture-mode=Default",
        *args,
        "file://" + os.path.abspath(page),
    ]
    try:
        done = subprocess.run(cmd, capture_output=True, timeout=180, check=False)
    except subprocess.TimeoutExpired:
        fail(f"chromium did not finish in 180 s: {' '.join(cmd)}")
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    if done.returncode != 0:
        fail(f"chromium exited with {done.returncode}: {done.stderr.decode(errors='replace')[-2000:]}")
    return done.stdout.decode("utf-8", errors="replace")


# --- the screenshot ---------------------------------------------------------------------------


def png_pixels(data):
    """(width, height, rows of pixel tuples) of an 8-bit non-interlaced PNG, decoded by hand."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        fail("the screenshot is not a PNG")
    pos, ihdr, idat = 8, None, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + length
    if ihdr is None:
        fail("the screenshot has no IHDR chunk")
    width, height, depth, colour, _, _, interlace = ihdr
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(colour)
    if depth != 8 or channels is None or interlace != 0:
        fail(f"unexpected PNG format (depth {depth}, colour type {colour}, interlace {interlace})")
    raw = zlib.decompress(b"".join(idat))
    stride = width * channels
    if len(raw) != height * (stride + 1):
        fail(f"the screenshot's pixel data has {len(raw)} bytes, not {height * (stride + 1)}")
    rows, prev = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        if kind == 1:
            for i in range(channels, stride):
                line[i] = (line[i] + line[i - channels]) & 0xFF
        elif kind == 2:
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        elif kind == 3:
            for i in range(stride):
                left = line[i - channels] if i >= channels else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif kind == 4:
            for i in range(stride):
                a = line[i - channels] if i >= channels else 0
                b = prev[i]
                c = prev[i - channels] if i >= channels else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 0xFF
        elif kind != 0:
            fail(f"unknown PNG filter {kind} in row {y}")
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def check_screenshot(path):
    data = open(path, "rb").read()
    if len(data) < MIN_PNG_BYTES:
        fail(f"the screenshot is {len(data)} bytes, under {MIN_PNG_BYTES}: nothing rendered?")
    width, height, channels, rows = png_pixels(data)
    if (width, height) != WINDOW:
        fail(f"the screenshot is {width}x{height}, not {WINDOW[0]}x{WINDOW[1]}")
    colours, background = set(), rows[0][:channels]
    inked_rows = 0
    for row in rows:
        pixels = {row[i : i + channels] for i in range(0, len(row), channels)}
        colours |= pixels
        inked_rows += pixels != {background}
    if len(colours) < MIN_COLOURS:
        fail(f"the screenshot has {len(colours)} colour(s): a blank or one-colour page")
    print(
        f"screenshot: {len(data)} bytes, {width}x{height}, {len(colours)} colours, "
        f"{inked_rows} of {height} rows not background"
    )


# --- the DOM ----------------------------------------------------------------------------------


class Dom(html.parser.HTMLParser):
    """What the checks need from Chromium's DOM dump."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack = []  # (tag, attrs) of open elements
        self.figures = {}  # figure id -> number of <svg> inside
        self.tables = {}  # data-controller -> iteration rows
        self.ids = set()
        self.external = []
        self.text = []
        self.title = ""

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag in RESOURCE_TAGS:
            self.external.append(f"<{tag}> element")
        for name, value in attrs.items():
            value = (value or "").strip()
            if name in RESOURCE_ATTRS and (re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", value) or value.startswith("//")):
                if not value.startswith("#"):
                    self.external.append(f'<{tag} {name}="{value}">')
            if name == "style" and re.search(r"url\(", value):
                self.external.append(f'<{tag} style="{value}">')
        if tag == "svg":
            for t, a in self.stack:
                if t == "figure" and "id" in a:
                    self.figures[a["id"]] = self.figures.get(a["id"], 0) + 1
        if tag == "figure" and "id" in attrs:
            self.figures.setdefault(attrs["id"], 0)
        if tag == "tr" and "iteration" in (attrs.get("class") or "").split():
            for t, a in reversed(self.stack):
                if t == "table" and "iterations" in (a.get("class") or "").split():
                    key = a.get("data-controller")
                    self.tables[key] = self.tables.get(key, 0) + 1
                    break
        if tag == "table" and "iterations" in (attrs.get("class") or "").split():
            self.tables.setdefault(attrs.get("data-controller"), 0)
        self.stack.append((tag, attrs))

    def handle_endtag(self, tag):
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i][0] == tag:
                del self.stack[i:]
                break

    def handle_data(self, data):
        self.text.append(data)
        if self.stack and self.stack[-1][0] == "title":
            self.title += data


def check_dom(dom_text, run_dir, summary):
    dom = Dom()
    dom.feed(dom_text)
    text = re.sub(r"\s+", " ", "".join(dom.text))
    if summary["scenario"] not in text or summary["scenario"] not in dom.title:
        fail(f"the page does not show the scenario name {summary['scenario']!r}")
    stems = sorted(f[:-4] for f in os.listdir(os.path.join(run_dir, "figures")) if f.endswith(".svg"))
    if not stems:
        fail(f"{run_dir}/figures has no SVG figure to check")
    for stem in stems:
        if dom.figures.get(f"figure-{stem}", 0) < 1:
            fail(f"figures/{stem}.svg is not on the page as an inline <svg> in <figure id=\"figure-{stem}\">")
    for run in summary["runs"]:
        want = len(run["per_iteration"])
        got = dom.tables.get(run["controller"])
        if got is None:
            fail(f"no per-iteration table for controller {run['controller']!r}")
        if got != want:
            fail(f"controller {run['controller']!r}: {got} iteration rows on the page, {want} in summary.json")
        if run.get("error") and re.sub(r"\s+", " ", run["error"]) not in text:
            fail(f"controller {run['controller']!r}'s error is not on the page")
    if "pd-baseline" not in dom.ids:
        fail("the page has no PD baseline section")
    if summary.get("pd_error") and re.sub(r"\s+", " ", summary["pd_error"]) not in text:
        fail("the PD baseline's error is not on the page")
    if dom.external:
        fail("the page names external resources: " + "; ".join(dom.external[:5]))
    rows = ", ".join(f"{c} {n}" for c, n in dom.tables.items())
    print(f"DOM: {len(stems)} inline SVG figures ({', '.join(stems)}); iteration rows {rows}; PD section; no external resource")


# --- the width ---------------------------------------------------------------------------------

MEASURE = (
    "<script>document.body.setAttribute('data-scroll-width',"
    " String(document.documentElement.scrollWidth));</script>"
)


def scroll_width(page, tmp, netlog):
    """The document's scrollWidth (px) in a WINDOW-wide viewport: a copy of `page` with a
    script that writes it on <body>, rendered with --dump-dom (the page itself has no script)."""
    text = open(page, encoding="utf-8").read()
    copy = os.path.join(tmp, "measure.html")
    with open(copy, "w", encoding="utf-8") as f:
        at = text.rfind("</body>")
        f.write(text[:at] + MEASURE + text[at:] if at >= 0 else text + MEASURE)
    dom = chromium(copy, f"--window-size={WINDOW[0]},{WINDOW[1]}", "--dump-dom", netlog=netlog)
    found = re.search(r'data-scroll-width="(\d+)"', dom)
    if not found:
        fail("the width measure found no scrollWidth in the DOM (did the script run?)")
    return int(found.group(1))


def check_width(page, tmp, netlog):
    wide = os.path.join(tmp, "wide.html")
    with open(wide, "w") as f:
        f.write('<!DOCTYPE html><html><body><div style="width:2000px">wide</div></body></html>')
    seen = scroll_width(wide, tmp, os.path.join(tmp, "netlog-wide.json"))
    if seen <= WINDOW[0]:
        fail(f"self-test: a 2000 px wide page measured {seen} px, not over {WINDOW[0]}")
    width = scroll_width(page, tmp, netlog)
    if width > WINDOW[0]:
        fail(f"the page is {width} px wide in a {WINDOW[0]} px window: something runs off the page")
    print(f"width: {width} px in a {WINDOW[0]} px window (self-test: a 2000 px page measured {seen} px)")


# --- the net log ------------------------------------------------------------------------------


def page_requests(netlog_path):
    """(requests made for the page, count of Chromium's own) from a net log."""
    log = json.load(open(netlog_path))
    types = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    starts = [e.get("params", {}) for e in log["events"] if types.get(e["type"]) == "URL_REQUEST_START_JOB"]
    ours, browser = [], 0
    for p in starts:
        url = p.get("url", "")
        if url.startswith("file:") or url.startswith("data:"):
            continue
        on_behalf_of_page = p.get("initiator", "not an origin") != "not an origin" or "file://" in (
            p.get("network_isolation_key", "") + p.get("site_for_cookies", "")
        )
        if on_behalf_of_page:
            ours.append(url)
        else:
            browser += 1
    return ours, browser


def self_test(tmp):
    """The net-log check must see a page's external request, or it proves nothing."""
    bad = os.path.join(tmp, "external.html")
    with open(bad, "w") as f:
        f.write('<!DOCTYPE html><html><body><img src="https://example.invalid/x.png"></body></html>')
    netlog = os.path.join(tmp, "self-test-netlog.json")
    chromium(bad, f"--window-size=400,300", f"--screenshot={os.path.join(tmp, 'self-test.png')}", netlog=netlog)
    seen, _ = page_requests(netlog)
    if not any("example.invalid" in u for u in seen):
        fail("self-test: the net-log check did not see a page's request to https://example.invalid")
    print("self-test: a page's external request is seen in the net log")


def main():
    if len(sys.argv) != 2:
        fail("usage: page_check.py RUN_DIR")
    run_dir = sys.argv[1]
    page = os.path.join(run_dir, "index.html")
    for needed in (page, os.path.join(run_dir, "summary.json")):
        if not os.path.isfile(needed):
            fail(f"{needed} is missing")
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    tmp = tempfile.mkdtemp(prefix="page-check-")
    try:
        self_test(tmp)
        shot = os.path.join(tmp, "screenshot.png")
        netlogs = [
            os.path.join(tmp, "netlog-screenshot.json"),
            os.path.join(tmp, "netlog-dom.json"),
            os.path.join(tmp, "netlog-width.json"),
        ]
        chromium(page, f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--screenshot={shot}", netlog=netlogs[0])
        if not os.path.isfile(shot):
            fail("chromium wrote no screenshot")
        keep = os.environ.get("PAGE_CHECK_SCREENSHOT")
        if keep:
            shutil.copy(shot, keep)
        check_screenshot(shot)
        dom = chromium(page, "--dump-dom", netlog=netlogs[1])
        check_dom(dom, run_dir, summary)
        check_width(page, tmp, netlogs[2])
        browser = 0
        for netlog in netlogs:
            ours, theirs = page_requests(netlog)
            if ours:
                fail("the page made network requests: " + ", ".join(ours[:5]))
            browser += theirs
        print(f"net log: no request from the page ({browser} background request(s) of Chromium's own, all failed by design)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"page check passed: {page}")


if __name__ == "__main__":
    main()
