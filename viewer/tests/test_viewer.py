"""The replay viewer in a real headless browser (Debian's Chromium through Playwright):
the self-contained page from `pherl replay` opens from file://, shows every recorded step,
seeks, plays and draws; `?src=` over http and the file picker load the same data; a
malformed or truncated recording shows a readable error instead of a blank canvas."""

import http.server
import math
import re
import shutil
import struct
import threading
import time
import zlib
from pathlib import Path

import pytest

from replay_helpers import HIGHWAY, ROOT, VIEWER, record, run_pherl, wait_loaded


def signature(pg):
    """What the page loaded, compactly: header fingerprint and per-step sizes."""
    return pg.evaluate(
        """[pherl.header.fingerprint, pherl.frames.length,
            pherl.frames.map(f => f.t + ':' + f.veh.length + ':' + f.field.join(',')).join(';')]"""
    )


def free_vehicle(rec, lane_gap=20.0, min_t=1):
    """(t, row) of a running vehicle with no other vehicle within `lane_gap` m of it on its
    lane and its action known, preferring one that is not at the road's ends."""
    cols = {c: i for i, c in enumerate(rec.header["vehicle_columns"])}
    for step in rec.steps[min_t:]:
        rows = [r for r in step["veh"] if not r[cols["flags"]] & 1]
        for r in rows:
            if r[cols["action"]] is None or not 60 < r[cols["pos"]] < 900:
                continue
            near = [
                q
                for q in rows
                if q is not r and q[cols["lane"]] == r[cols["lane"]] and abs(q[cols["pos"]] - r[cols["pos"]]) < lane_gap
            ]
            if not near:
                return step["t"], r, cols
    raise AssertionError("no isolated vehicle in the recording")


def inside_vehicle(pg, row, cols):
    """A CSS pixel inside the drawn vehicle `row`: 3 px behind its front bumper."""
    fx, fy = pg.evaluate(f"pherl.worldToScreen({row[cols['x']]}, {row[cols['y']]})")
    ang = math.radians(90 - row[cols["angle"]])
    return fx - 3 * math.cos(ang), fy + 3 * math.sin(ang)


def field_rgb(v):
    """The viewer's diverging scale: blue (-1), white (0), red (+1)."""
    v = max(-1.0, min(1.0, v))
    t = round(255 * (1 - abs(v)))
    return (255, t, t) if v >= 0 else (t, t, 255)


def hex_rgb(h):
    return tuple(int(h[i : i + 2], 16) for i in (1, 3, 5))


def png_pixels(data: bytes):
    """Decodes an 8-bit RGB/RGBA PNG (what Chromium writes): (width, height, rows of bytes, channels)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos : pos + 8])
        chunk = data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", chunk[:10])
            assert depth == 8 and ctype in (2, 6), (depth, ctype)
            ch = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * ch
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - ch] if i >= ch else 0
            b = prev[i]
            c = prev[i - ch] if i >= ch else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, rows, ch


def test_inline_page_opens_from_file_url_with_every_recorded_step(page, highway):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    n = page.evaluate("pherl.frames.length")
    assert n == len(highway.steps) == highway.end["frames"], (n, len(highway.steps))
    assert page.evaluate("pherl.frame") == 0
    assert page.evaluate("pherl.header.scenario.name") == highway.header["scenario"]["name"]
    assert "highway" in page.title()
    assert page.is_visible("#view") and not page.is_visible("#error")
    assert page.text_content("#stepLabel").startswith(f"step 0 / {n - 1}")


def test_seek_shows_step_n_on_the_canvas(page, highway):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    t, row, cols = free_vehicle(highway)
    page.evaluate(f"pherl.seek({t})")
    assert page.evaluate("pherl.frame") == t
    assert page.text_content("#stepLabel").startswith(f"step {t} /")
    x, y = inside_vehicle(page, row, cols)
    want = hex_rgb(page.evaluate(f"pherl.actionColor({row[cols['action']]})"))
    got = tuple(page.evaluate(f"pherl.pixel({x}, {y})")[:3])
    assert got == want, f"step {t}: vehicle {row[0]} ({highway.header['actions'][row[cols['action']]]}) at ({x:.1f}, {y:.1f}) shows {got}, want {want}"
    # At step 0 no vehicle is on the road: the same pixel shows its zone's pheromone.
    page.evaluate("pherl.seek(0)")
    zone = next(
        z for z in highway.header["zones"] if z["lane"] == row[cols["lane"]] and z["start"] <= row[cols["pos"]] < z["end"]
    )
    value = highway.steps[0]["field"][zone["id"]]
    got0 = tuple(page.evaluate(f"pherl.pixel({x}, {y})")[:3])
    assert all(abs(a - b) <= 1 for a, b in zip(got0, field_rgb(value))), (got0, value, field_rgb(value))
    assert got0 != got
    # seek clamps.
    page.evaluate("pherl.seek(1e9)")
    assert page.evaluate("pherl.frame") == len(highway.steps) - 1


def test_hover_shows_the_values_of_a_vehicle_and_of_a_zone(page, highway):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    t, row, cols = free_vehicle(highway)
    page.evaluate(f"pherl.seek({t})")
    x, y = inside_vehicle(page, row, cols)
    box = page.locator("#view").bounding_box()
    page.mouse.move(box["x"] + x, box["y"] + y)
    tip = page.locator("#tip")
    tip.wait_for(state="visible")
    text = tip.text_content()
    assert f"vehicle {row[cols['id']]}" in text and "m/s" in text, text
    assert highway.header["actions"][row[cols["action"]]] in text, text
    page.evaluate("pherl.seek(0)")
    page.mouse.move(box["x"] + x + 1, box["y"] + y)
    page.wait_for_function("document.getElementById('tip').textContent.startsWith('zone')")
    assert "pheromone" in tip.text_content()


def test_play_advances_frames_and_pause_stops(page, highway):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    page.evaluate("pherl.seek(0); pherl.setSpeed(20); pherl.play()")
    page.wait_for_function("pherl.frame >= 5", timeout=10_000)
    page.evaluate("pherl.pause()")
    f = page.evaluate("pherl.frame")
    time.sleep(0.3)
    assert page.evaluate("pherl.frame") == f and not page.evaluate("pherl.playing")
    # The play button toggles too.
    page.click("#play")
    page.wait_for_function(f"pherl.frame > {f}", timeout=10_000)
    page.click("#play")
    assert not page.evaluate("pherl.playing")


def test_screenshot_is_not_blank(page, highway, tmp_path):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    t, _, _ = free_vehicle(highway)
    page.evaluate(f"pherl.seek({t})")
    shot = page.locator("#view").screenshot(path=str(tmp_path / "view.png"))
    w, h, rows, ch = png_pixels(shot)
    colours = {}
    for r in rows[:: max(1, h // 120)]:
        for i in range(0, len(r), ch * 2):
            c = r[i : i + 3]
            colours[c] = colours.get(c, 0) + 1
    total = sum(colours.values())
    background = max(colours.values())
    assert len(colours) >= 8, f"only {len(colours)} colours"
    assert background / total < 0.9, "mostly one colour"
    # Field colours (reds / blues) and vehicle colours are present.
    assert any(c[0] > 200 and c[1] < 200 and c[2] < 200 for c in colours), "no pheromone red"
    assert any(max(c) < 60 for c in colours), "no dark vehicle"
    # A full-page screenshot for a person to look at.
    page.screenshot(path=str(ROOT / "target" / "viewer-highway.png") if (ROOT / "target").is_dir() else str(tmp_path / "page.png"), full_page=True)


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture
def http_root(tmp_path, highway):
    """The viewer and the recording served over http on 127.0.0.1 (a free port), stopped after the test."""
    shutil.copy(VIEWER, tmp_path / "index.html")
    shutil.copy(highway.ndjson, tmp_path / "run.ndjson")

    def handler(*a, **kw):
        return _Quiet(*a, directory=str(tmp_path), **kw)

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    server.timeout = 5
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def test_http_src_and_file_picker_load_the_same_data_as_the_inline_page(page, highway, http_root):
    page.goto(highway.html.as_uri())
    assert wait_loaded(page) is None
    inline = signature(page)

    page.goto(f"{http_root}/index.html?src=run.ndjson")
    assert wait_loaded(page) is None
    assert signature(page) == inline

    page.goto(VIEWER.as_uri())
    assert page.is_visible("#empty") and not page.is_visible("#main")
    page.set_input_files("#file", str(highway.ndjson))
    assert wait_loaded(page) is None
    assert signature(page) == inline
    assert page.evaluate("pherl.frames.length") == len(highway.steps)


def test_src_from_a_file_url_explains_why_it_cannot_load(page, highway, tmp_path):
    shutil.copy(VIEWER, tmp_path / "index.html")
    shutil.copy(highway.ndjson, tmp_path / "run.ndjson")
    page.goto((tmp_path / "index.html").as_uri() + "?src=run.ndjson")
    err = wait_loaded(page)
    assert err and "file://" in err and "pherl replay" in err, err
    assert page.is_visible("#error")


def _truncations(rec):
    text = rec.ndjson.read_text()
    lines = text.splitlines()
    n = len(lines)
    mid = "\n".join(lines[: n // 2]) + "\n" + lines[n // 2][: len(lines[n // 2]) // 2]
    return {
        # name: (text, the line the error names, words in the message)
        "cut mid-line": (mid, n // 2 + 1, "truncated"),
        "cut at a line end": ("\n".join(lines[:-1]) + "\n", n, "truncated"),
        "not a recording": ("hello, world\n", 1, "header"),
        "damaged line": ("\n".join(lines[:3] + ['{"type":"step","t":2,"veh":[[1,'] + lines[4:]) + "\n", 4, "JSON"),
        "empty": ("", 1, "empty"),
    }


@pytest.mark.parametrize("case", ["cut mid-line", "cut at a line end", "not a recording", "damaged line", "empty"])
def test_malformed_or_truncated_recording_shows_a_readable_error(page, highway, tmp_path, case):
    text, line, word = _truncations(highway)[case]
    bad = tmp_path / "bad.ndjson"
    bad.write_text(text)
    # Through the file picker.
    page.goto(VIEWER.as_uri())
    page.set_input_files("#file", str(bad))
    err = wait_loaded(page)
    assert err and f"line {line}:" in err and word.lower() in err.lower(), err
    assert page.is_visible("#error") and not page.is_visible("#view")
    assert f"line {line}" in page.text_content("#error")
    # Inlined by hand (pherl replay refuses such files, see below).
    if text.strip():
        page_text = VIEWER.read_text().replace(
            '<script id="pherl-data" type="application/x-ndjson"></script>',
            '<script id="pherl-data" type="application/x-ndjson">\n' + text.replace("<", "\\u003c") + "</script>",
        )
        (tmp_path / "bad.html").write_text(page_text)
        page.goto((tmp_path / "bad.html").as_uri())
        err = wait_loaded(page)
        assert err and f"line {line}:" in err, err
        assert page.is_visible("#error")


def test_pherl_replay_rejects_a_truncated_recording_naming_the_line(pherl_bin, highway, tmp_path):
    text, line, _ = _truncations(highway)["cut mid-line"]
    bad = tmp_path / "bad.ndjson"
    bad.write_text(text)
    r = run_pherl(pherl_bin, "replay", bad, "--html", tmp_path / "bad.html", check=False)
    assert r.returncode != 0
    assert f"line {line}:" in r.stderr and "truncated" in r.stderr, r.stderr
    assert not (tmp_path / "bad.html").exists()


def test_junction_legs_are_drawn_where_the_vehicles_are(page, intersection):
    page.goto(intersection.html.as_uri())
    assert wait_loaded(page) is None
    cols = {c: i for i, c in enumerate(intersection.header["vehicle_columns"])}
    # A northbound vehicle (SUMO angle 0) half-way up south_in, isolated on its leg.
    for step in intersection.steps:
        rows = [r for r in step["veh"] if not r[cols["flags"]] & 1]
        north = [r for r in rows if abs(r[cols["angle"]]) < 0.1 and -90 < r[cols["y"]] < -20 and r[cols["action"]] is not None]
        for r in north:
            if all(q is r or abs(q[cols["y"]] - r[cols["y"]]) > 12 or abs(q[cols["x"]] - r[cols["x"]]) > 4 for q in rows):
                t, row = step["t"], r
                break
        else:
            continue
        break
    else:
        raise AssertionError("no isolated northbound vehicle")
    page.evaluate(f"pherl.seek({t})")
    x, y = inside_vehicle(page, row, cols)
    want = hex_rgb(page.evaluate(f"pherl.actionColor({row[cols['action']]})"))
    assert tuple(page.evaluate(f"pherl.pixel({x}, {y})")[:3]) == want
    # The legs cross: the vertical leg's pixels lie above and below the horizontal one.
    (cx, cy) = page.evaluate("pherl.worldToScreen(1.6, 50)")
    (hx, hy) = page.evaluate("pherl.worldToScreen(-50, -1.6)")
    assert abs(cx - page.evaluate("pherl.worldToScreen(1.6, -50)")[0]) < 1e-6 and cy < hy


def test_a_3600_step_run_of_100_vehicles_records_fast_and_plays_smoothly(page, pherl_bin, tmp_path):
    """The measurement of issue 16: a 3600-step highway run with 100 vehicles on the road
    the whole time (a 100 km road), recorded and played in the headless browser."""
    cfg = tmp_path / "long.yaml"
    cfg.write_text(
        "scenario:\n  kind: highway\n  lanes: 3\n  length: 100000\n  zones_per_lane: 40\n"
        "  max_agents: 100\n  max_steps: 3600\n  demand: {vehicles: 100, depart_speed: 20}\n"
        "  blockage: {position_min: 20000, position_max: 30000, start_time_min: 300, start_time_max: 600}\n"
    )
    rec = record(pherl_bin, tmp_path, "long", None, cfg, "--policy", "heuristic")
    assert len(rec.steps) == 3601
    assert max(len(s["veh"]) for s in rec.steps) == 100
    seconds = float(re.search(r" in ([0-9.]+) s$", rec.stdout.splitlines()[0]).group(1))
    size_mb = rec.ndjson.stat().st_size / 1e6
    t0 = time.time()
    page.goto(rec.html.as_uri())
    assert wait_loaded(page) is None
    load_s = time.time() - t0
    page.evaluate("pherl.seek(1000); pherl.setSpeed(0); pherl.play()")
    time.sleep(3)
    stats = page.evaluate("pherl.stats")
    page.evaluate("pherl.pause()")
    print(
        f"\n3600-step run, 100 vehicles: recorded in {seconds:.3f} s, {size_mb:.1f} MB; "
        f"page loaded in {load_s:.1f} s; playing every frame: {stats['fps']:.0f} frames/s, "
        f"{stats['drawMs']:.2f} ms per draw"
    )
    # Generous bounds (a loaded CI machine); the README reports the measured numbers.
    assert seconds < 5.0
    assert stats["fps"] >= 20 and stats["drawMs"] < 16


def test_an_episode_recorded_from_python_opens_in_the_viewer(page, tmp_path):
    """`pherl.record` with a Python callable writes a page the viewer shows, every frame."""
    import numpy as np

    import pherl

    out, html = tmp_path / "py.ndjson", tmp_path / "py.html"
    stay = lambda obs, mask, active: np.zeros(active.shape[0], dtype=np.int64)  # noqa: E731
    r = pherl.record(HIGHWAY, stay, out, seed=1, html=html)
    page.goto(html.as_uri())
    assert wait_loaded(page) is None
    assert page.evaluate("pherl.frames.length") == r["frames"] > 1
    assert page.evaluate("pherl.header.policy.name") == "python"
    assert page.is_visible("#view") and not page.is_visible("#error")
