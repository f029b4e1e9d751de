#!/usr/bin/env python3
"""The web page in headless Chromium, against calibd on a paced replay:
the page loads, the live picture changes and has a board drawn on it,
"capture" adds a view, "discard" removes one. Screenshots are kept in
--artefacts. Exit 0 passed, 1 failed, 77 skipped (no browser can run here).

    test_browser.py --calibd BIN --data DIR --artefacts DIR
"""
import argparse
import os
import shutil
import sys
import tempfile
import time

from webtest import Calibd, DevTools, end_session, free_port, replay_dir, wait_until

# The picture as the page shows it: a checksum of its pixels, and how many are
# strongly coloured (the source is grey: colour is what calibd drew).
PICTURE = """(() => {
  const img = document.getElementById('live');
  if (!img || !img.complete || !img.naturalWidth) return null;
  const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  const g = c.getContext('2d');
  g.drawImage(img, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  let hash = 0, coloured = 0;
  for (let i = 0; i < d.length; i += 4) {
    hash = (hash * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) >>> 0;
    if (Math.max(d[i], d[i + 1], d[i + 2]) - Math.min(d[i], d[i + 1], d[i + 2]) > 80) coloured++;
  }
  return { width: c.width, height: c.height, hash, coloured };
})()"""


def views_shown(page):
    text = page.evaluate("(document.getElementById('views-count') || {}).textContent")
    return int(text) if text and text.isdigit() else None


def check_live_picture(page, shots):
    first = wait_until(lambda: page.evaluate(PICTURE), 30, step=0.2, what="the live picture")
    print(f"live picture {first['width']}x{first['height']}, {first['coloured']} drawn pixels")
    page.screenshot(os.path.join(shots, "1-loaded.png"))
    assert first["width"] == 640, first
    changed = wait_until(lambda: (lambda p: p if p and p["hash"] != first["hash"] else None)(page.evaluate(PICTURE)),
                         2.0, step=0.1, what="the live picture to change within 2 s")
    # Every replayed image holds the board; a frame whose search ran out of time on
    # a busy machine has none drawn, so look at a few.
    drawn = wait_until(lambda: (lambda p: p if p and p["coloured"] > 300 else None)(page.evaluate(PICTURE)), 10,
                       step=0.1, what="a board drawn on the live picture")
    print(f"board drawn: {drawn['coloured']} coloured pixels")


def check_capture(page, d, shots):
    # The replay holds each board still for a while; the gate's own choices settle first.
    wait_until(lambda: views_shown(page), 60, step=0.2, what="the first accepted view on the page")
    stable = None
    end = time.monotonic() + 60
    while time.monotonic() < end:
        before = views_shown(page)
        time.sleep(1.5)
        if views_shown(page) == before:
            stable = before
            break
    assert stable is not None, "the views count never settled"
    forced = d.camera()["decisions"].get("forced", 0)
    page.evaluate("document.querySelector('button[data-cmd=capture]').click()")
    # The gate may take a view of its own meanwhile (a slow machine settles late): the
    # capture is the forced decision, and the count shown after it.
    wait_until(lambda: d.camera()["decisions"].get("forced", 0) > forced, 30, step=0.2,
               what="the capture to reach the gate (a forced decision)")
    n = wait_until(lambda: (lambda v: v if v and v > stable else None)(views_shown(page)), 30, step=0.2,
                   what=f"the views count to go up from {stable} after capture")
    wait_until(lambda: page.evaluate("document.querySelectorAll('#thumbs .thumb').length") == n, 10,
               what=f"{n} thumbnails")
    page.screenshot(os.path.join(shots, "2-captured.png"))
    print(f"capture: {stable} -> {n} views")
    return n


def check_discard(page, d, shots, n):
    d.control({"cmd": "stop"})  # no new views while we count
    wait_until(lambda: d.camera()["state"] != "capturing", 10, what="capture to stop")
    n = wait_until(lambda: views_shown(page) if views_shown(page) == d.camera()["views"] else None, 10,
                   what="the page to agree with calibd")
    victim = page.evaluate("document.querySelector('#thumbs .thumb button.discard').dataset.view")
    page.evaluate("document.querySelector('#thumbs .thumb button.discard').click()")
    wait_until(lambda: views_shown(page) == n - 1, 10, step=0.2, what=f"{n - 1} views after discard")
    ids = [v["id"] for v in d.control({"cmd": "views"})["views"]]
    assert int(victim) not in ids, f"view {victim} is still kept: {ids}"
    wait_until(lambda: page.evaluate(f"!document.querySelector('#thumbs .thumb[data-view=\"{victim}\"]')"), 10,
               what="the discarded thumbnail to go")
    page.screenshot(os.path.join(shots, "3-discarded.png"))
    print(f"discard: view {victim}, {n} -> {n - 1} views")


def check_report_link(page, shots):
    """The page's report link gives the report the daemon draws, as a PNG."""
    r = page.evaluate("""(async () => {
        const a = document.getElementById('report-link');
        const res = await fetch(a.href);
        const blob = await res.blob();
        const img = await createImageBitmap(blob);
        return { status: res.status, type: res.headers.get('Content-Type'), width: img.width, height: img.height,
                 bytes: blob.size };
    })()""")
    assert r["status"] == 200 and r["type"] == "image/png", f"the report link: {r}"
    assert r["width"] >= 640 and r["height"] >= 480, f"the report is {r['width']}x{r['height']}"
    print(f"report link: {r['width']}x{r['height']} PNG, {r['bytes']} bytes")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--artefacts", required=True)
    a = ap.parse_args()
    data = os.path.join(a.data, "opencv-left")
    shots = a.artefacts
    shutil.rmtree(shots, ignore_errors=True)
    os.makedirs(shots)
    tmp = tempfile.mkdtemp(prefix="calibd-browser-")
    frames = replay_dir(data, tmp, ["left01.jpg", "left02.jpg", "left03.jpg"], 6)
    d = Calibd(a.calibd, tmp, f"replay:{frames}?fps=10&loop=1", f"127.0.0.1:{free_port()}")
    page = None
    ok = False
    try:
        page = DevTools(tmp)
        page.navigate(d.url("/"))
        wait_until(lambda: page.evaluate("(document.getElementById('state') || {}).textContent"), 30,
                   what="the page to show the camera's state")
        check_live_picture(page, shots)
        n = check_capture(page, d, shots)
        check_discard(page, d, shots, n)
        check_report_link(page, shots)
        ok = True
    finally:
        rc = end_session(page, d, ok, shots, tmp)
    assert rc == 0, f"calibd exited with {rc}"
    print(f"screenshots in {shots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
