#!/usr/bin/env python3
"""Render Outrider GeoJSON exports (`hil_sim ... --export-geojson`,
`base_daemon journal export ... --geojson`) as one PNG, side by side.

Draws each file's features by `kind` as a GIS would style them: edges by
final belief (open green, blocked red, unknown amber dashed), routes wide
and pale, tracks thin, waits as rings sized by duration, sense results as
diamonds, nodes labelled. Writes an HTML page with inline SVG and has
headless Chromium screenshot it (no Python packages needed).

    python3 tests/peers/geojson_png.py OUT.png A.geojson [B.geojson ...]
"""

import html
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

W, H, PAD = 560, 520, 40
STATE = {"open": "#2e9d4a", "blocked": "#d62728", "unknown": "#e0a000"}
ROBOT = ["#1f77b4", "#9467bd", "#8c564b", "#17becf"]


def panel(fc, x0):
    feats = fc["features"]
    pts = []
    for f in feats:
        g = f["geometry"]
        pts += [g["coordinates"]] if g["type"] == "Point" else g["coordinates"]
    lon0 = sum(p[0] for p in pts) / len(pts)
    lat0 = sum(p[1] for p in pts) / len(pts)
    kx = math.cos(math.radians(lat0)) * 111_320.0
    ky = 110_574.0
    xs = [(p[0] - lon0) * kx for p in pts]
    ys = [(p[1] - lat0) * ky for p in pts]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    s = (min(W, H) - 2 * PAD) / span
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2

    def px(p):
        return (x0 + W / 2 + ((p[0] - lon0) * kx - cx) * s,
                H / 2 + 20 - ((p[1] - lat0) * ky - cy) * s)

    def path(coords):
        return " ".join("%.1f,%.1f" % px(p) for p in coords)

    robots = sorted({f["properties"]["robot"] for f in feats if "robot" in f["properties"]})
    color = {r: ROBOT[i % len(ROBOT)] for i, r in enumerate(robots)}
    out = []
    title = fc.get("planner") or fc.get("mission", "")
    ms = [f["properties"].get("makespan_s") for f in feats if f["properties"]["kind"] == "route"]
    ms = next((m for m in ms if m is not None), None)
    if ms is not None:
        title += " — makespan %.0f s" % ms
    out.append('<text x="%d" y="24" class="t">%s</text>' % (x0 + 12, html.escape(title)))
    for kind in ["route", "edge", "track", "wait", "sense", "node"]:
        for f in (f for f in feats if f["properties"]["kind"] == kind):
            p, g = f["properties"], f["geometry"]["coordinates"]
            if kind == "edge":
                dash = ' stroke-dasharray="6 4"' if p["state"] == "unknown" else ""
                out.append('<polyline points="%s" stroke="%s" stroke-width="3" fill="none"%s>'
                           '<title>%s %s (%s)</title></polyline>'
                           % (path(g), STATE[p["state"]], dash, p["edge"], p["state"], p["source"]))
            elif kind == "route":
                out.append('<polyline points="%s" stroke="%s" stroke-width="12" opacity="0.25" '
                           'fill="none" stroke-linejoin="round"/>' % (path(g), color[p["robot"]]))
            elif kind == "track":
                out.append('<polyline points="%s" stroke="%s" stroke-width="1.5" fill="none"/>'
                           % (path(g), color[p["robot"]]))
            elif kind == "wait":
                x, y = px(g)
                r = 5 + min(math.sqrt(p["duration_s"]), 20)
                out.append('<circle cx="%.1f" cy="%.1f" r="%.1f" stroke="%s" stroke-width="2" '
                           'fill="none"/><text x="%.1f" y="%.1f" class="s">%s waited %.0f s</text>'
                           % (x, y, r, color[p["robot"]], x + r + 3, y + 4, p["robot"], p["duration_s"]))
            elif kind == "sense":
                x, y = px(g)
                out.append('<path d="M%.1f %.1fl6 6l-6 6l-6 -6z" fill="%s" stroke="black"/>'
                           '<text x="%.1f" y="%.1f" class="s">%s: %s %s</text>'
                           % (x, y - 6, STATE[p["result"]], x + 8, y - 8, p["robot"], p["edge"], p["result"]))
            elif kind == "node":
                x, y = px(g)
                out.append('<circle cx="%.1f" cy="%.1f" r="3" fill="#333"/>'
                           '<text x="%.1f" y="%.1f" class="n">%s</text>' % (x, y, x + 5, y - 5, p["name"]))
    for i, r in enumerate(robots):
        out.append('<rect x="%d" y="%d" width="14" height="4" fill="%s"/><text x="%d" y="%d" class="s">%s</text>'
                   % (x0 + 12, H - 40 + 14 * i, color[r], x0 + 30, H - 35 + 14 * i, html.escape(r)))
    return "\n".join(out)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, files = sys.argv[1], sys.argv[2:]
    body = "\n".join(panel(json.load(open(f)), i * W) for i, f in enumerate(files))
    width = W * len(files)
    page = ("<!doctype html><html><body style='margin:0;background:#fff'>"
            "<svg xmlns='http://www.w3.org/2000/svg' width='%d' height='%d' "
            "style='font-family:sans-serif'><style>.t{font-size:16px;font-weight:bold}"
            ".s{font-size:11px}.n{font-size:10px;fill:#333}</style>%s</svg></body></html>"
            % (width, H, body))
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if not browser:
        sys.exit("geojson_png.py: chromium not found (apt-get install chromium)")
    with tempfile.TemporaryDirectory() as d:
        page_path = os.path.join(d, "export.html")
        with open(page_path, "w") as f:
            f.write(page)
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                        "--hide-scrollbars", "--screenshot=" + os.path.abspath(out),
                        "--window-size=%d,%d" % (width, H), "file://" + page_path],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    print("wrote", out)


if __name__ == "__main__":
    main()
