#!/usr/bin/env python3
"""A rig's tab of the web page in headless Chromium, against calibd on two paced
replays of a rendered stereo pair with a rig of both: the tab shows both
cameras' live pictures side by side, over each the kept instants' boards and
the outline of the board the guidance asks for (the very points the status
carries, drawn inside the picture), the rig's progress (instants, each
camera's baseline and rotation with their sigmas) and the guidance's sentence;
the camera tabs still work. Screenshots in --artefacts. Exit 0 passed, 1
failed, 77 skipped (no browser can run here).

    test_browser_rig.py --calibd BIN --writer write_stereo_pair --artefacts DIR
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

from webtest import Calibd, DevTools, end_session, free_port, wait_until

PATTERN = "chessboard:9x6:0.03"

# What the rig's tab shows: per camera its picture and the overlay's shapes.
SHOWN = """(() => {
  const figs = [...document.querySelectorAll('#rig-cameras figure')];
  return {
    hidden: getComputedStyle(document.getElementById('rig')).display === 'none',
    cameraShown: getComputedStyle(document.getElementById('camera')).display !== 'none',
    instants: document.getElementById('rig-instants').textContent,
    guidance: document.getElementById('rig-guidance').textContent,
    poses: [...document.querySelectorAll('#rig-poses tr[data-camera]')].map((tr) =>
      [tr.dataset.camera, ...[...tr.querySelectorAll('td')].map((td) => td.textContent)]),
    cameras: figs.map((f) => {
      const img = f.querySelector('img'), svg = f.querySelector('svg');
      const box = (e) => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
      const target = svg.querySelector('polygon.outline');
      return {
        name: f.dataset.camera, width: img.naturalWidth, src: img.getAttribute('src'),
        viewBox: svg.getAttribute('viewBox'), kept: svg.querySelectorAll('polygon.kept').length,
        target: target ? target.getAttribute('points') : null,
        targetBox: target ? box(target) : null, imgBox: box(img),
      };
    }),
  };
})()"""


def config(workdir, http):
    cams = "".join(f"  - name: {n}\n    source: replay:{os.path.join(workdir, n)}?fps=5&clock=recording\n"
                   f"    pattern: {json.dumps(PATTERN)}\n    detector: {{ time_budget_ms: 5000 }}\n"
                   for n in ("left", "right"))
    # min_instants above what the recording holds: the rig keeps collecting, with a target.
    return (f"http: {{ listen: {json.dumps(http)} }}\ncameras:\n{cams}rigs:\n  - name: front\n"
            "    cameras: [left, right]\n    sync_tolerance_ms: 8\n    stop: { min_instants: 40 }\n")


def rig_status(d):
    rigs = d.control({"cmd": "status"}).get("rigs", [])
    return rigs[0] if rigs else None


def points(text):
    return [[float(v) for v in p.split(",")] for p in text.split()]


def check_rig_tab(page, d, shots):
    st = wait_until(lambda: (lambda r: r if r and r["instants"] >= 6 and r.get("target") else None)(rig_status(d)),
                    150, step=0.5, what="the rig to keep 6 instants and ask for a target")
    print(f"rig: {st['instants']} instants, state {st['state']}, guidance: {st['guidance']}")

    def agrees():
        now, shown = rig_status(d), page.evaluate(SHOWN)
        if shown["hidden"] or len(shown["cameras"]) != 2 or shown["instants"] != str(now["instants"]):
            return None
        for cam, c in zip(now["cameras"], shown["cameras"]):
            if c["name"] != cam["name"] or c["kept"] != len(cam["kept_outlines_px"]) or not c["width"]:
                return None
            if (c["target"] is None) != ("target_outline_px" not in cam):
                return None
        return now, shown
    now, shown = wait_until(agrees, 30, step=0.3, what="the rig's tab to agree with calibd's status")
    page.screenshot(os.path.join(shots, "1-rig.png"))
    assert not shown["cameraShown"], "the camera's section shows under the rig's tab"
    assert shown["guidance"] == now["guidance"], (shown["guidance"], now["guidance"])
    assert "where left and right both see it" in shown["guidance"], shown["guidance"]
    for cam, c in zip(now["cameras"], shown["cameras"]):
        assert c["src"] == "/api/live?camera=" + cam["name"], c["src"]
        assert c["viewBox"] == "0 0 %d %d" % tuple(cam["image_size"]), c["viewBox"]
        assert c["kept"] == len(cam["kept_outlines_px"]) > 0, c
        target = points(c["target"])
        assert target == cam["target_outline_px"], (target, cam["target_outline_px"])
        l, t, r, b = c["targetBox"]
        il, it, ir, ib = c["imgBox"]
        assert r - l > 20 and b - t > 20, f"{cam['name']}: the target outline is not drawn: {c['targetBox']}"
        assert il <= l and it <= t and r <= ir and b <= ib, f"{cam['name']}: the outline leaves the picture: {c}"
        print(f"{cam['name']}: picture {c['width']} px wide, {c['kept']} kept boards, target {target}")
    right = dict((row[0], row[1:]) for row in shown["poses"])["right"]
    baseline = float(right[0].split()[0])
    assert abs(baseline - 1000 * now["cameras"][1]["baseline_m"]) < 0.06, (right, now["cameras"][1]["baseline_m"])
    assert abs(baseline - 120.1) < 2.0, f"the rendered pair is 120 mm apart, the page says {right[0]}"
    assert right[2].endswith(" mm") and right[3].endswith("°"), right
    print(f"right in the rig: {right}")
    # The rig's report link gives the picture calibd draws of the rig from above.
    r = page.evaluate("""(async () => {
        const a = document.getElementById('rig-report-link');
        const res = await fetch(a.href);
        const blob = await res.blob();
        const img = await createImageBitmap(blob);
        return { href: a.getAttribute('href'), status: res.status, type: res.headers.get('Content-Type'),
                 width: img.width, height: img.height };
    })()""")
    assert r["href"] == "/api/report.png?rig=" + now["name"], r
    assert r["status"] == 200 and r["type"] == "image/png", f"the rig's report link: {r}"
    assert (r["width"], r["height"]) == (1200, 760), f"the rig's report is {r['width']}x{r['height']}"


def check_camera_tab(page, shots):
    page.evaluate("document.querySelector('#tabs button[data-camera=left]').click()")
    wait_until(lambda: page.evaluate("getComputedStyle(document.getElementById('camera')).display !== 'none'"
                                     " && getComputedStyle(document.getElementById('rig')).display === 'none'"
                                     " && document.getElementById('live').getAttribute('src') === '/api/live?camera=left'"
                                     " && !!document.getElementById('state').textContent"), 10,
               what="the camera tab after the rig's")
    assert page.evaluate("document.querySelectorAll('#rig-cameras img').length") == 0, "the rig's streams go on"
    page.screenshot(os.path.join(shots, "2-camera.png"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--writer", required=True)
    ap.add_argument("--artefacts", required=True)
    a = ap.parse_args()
    shots = a.artefacts
    shutil.rmtree(shots, ignore_errors=True)
    os.makedirs(shots)
    tmp = tempfile.mkdtemp(prefix="calibd-browser-rig-")
    subprocess.run([a.writer, tmp, "12", "4"], check=True, stdout=subprocess.DEVNULL)
    http = f"127.0.0.1:{free_port()}"
    d = Calibd(a.calibd, tmp, None, http, config=config(tmp, http))
    page = None
    ok = False
    try:
        page = DevTools(tmp)
        page.navigate(d.url("/#rig:front"))
        check_rig_tab(page, d, shots)
        check_camera_tab(page, shots)
        ok = True
    finally:
        rc = end_session(page, d, ok, shots, tmp)
    assert rc == 0, f"calibd exited with {rc}"
    print(f"screenshots in {shots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
