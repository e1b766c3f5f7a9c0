"""Helpers and fixtures of the viewer's browser tests (conftest.py re-exports the fixtures;
this module has its own name so that `python/tests`' conftest cannot shadow it): the pherl binary, recordings made with it, and
Debian's Chromium driven by Playwright (Playwright cannot download its own browser here).

The binary is `$PHERL_BIN`, else the newest of `{CARGO_TARGET_DIR:-target}/{debug,release}/pherl`
(`scripts/test` runs `cargo test --workspace` first, which builds `target/debug/pherl`), else
one built now with `cargo build --release -p pherl`. The browser is `$CHROMIUM`, else
`/usr/bin/chromium`.
"""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VIEWER = ROOT / "viewer" / "index.html"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

# A small highway run: 3 lanes, 30 vehicles, a blockage from 5-10 s.
HIGHWAY = """\
scenario:
  kind: highway
  lanes: 3
  length: 1000
  max_agents: 30
  max_steps: 600
  demand: {vehicles: 30, depart_speed: 20}
  blockage: {start_time_min: 5, start_time_max: 10}
"""


def _candidates():
    target = Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target")
    if not target.is_absolute():
        target = ROOT / target
    exe = "pherl.exe" if os.name == "nt" else "pherl"
    return [target / "debug" / exe, target / "release" / exe]


def _embedded_viewer_is_current(binary: Path, tmp: Path) -> bool:
    """Whether `binary` inlines the viewer/index.html of this checkout."""
    rec = tmp / "probe.ndjson"
    page = tmp / "probe.html"
    rec.write_text(
        '{"type":"header","format":"pherl-replay","version":1,"zones":[],"actions":["stay"],'
        '"vehicle_columns":["id","x","y","angle","lane","pos","speed","action","flags"],'
        '"blockages":[],"network":{"lanes":[{"id":0}],"bounds":[0,0,1,1]}}\n'
        '{"type":"step","t":0,"veh":[],"field":[],"blocked":[],"metrics":{}}\n{"type":"end","frames":1}\n'
    )
    r = subprocess.run([str(binary), "replay", str(rec), "--html", str(page)], capture_output=True)
    if r.returncode != 0:
        return False
    html = page.read_text()
    start = html.index('<script id="pherl-data" type="application/x-ndjson">')
    end = html.index("</script>", start)
    empty = html[:start] + '<script id="pherl-data" type="application/x-ndjson"></script>' + html[end + 9 :]
    return empty == VIEWER.read_text()


@pytest.fixture(scope="session")
def pherl_bin(tmp_path_factory) -> Path:
    if os.environ.get("PHERL_BIN"):
        return Path(os.environ["PHERL_BIN"])
    tmp = tmp_path_factory.mktemp("probe")
    found = sorted((p for p in _candidates() if p.is_file()), key=lambda p: p.stat().st_mtime, reverse=True)
    for p in found:
        if _embedded_viewer_is_current(p, tmp):
            return p
    # None, or all built before viewer/index.html changed (it is compiled in): build one
    # (cargo is part of the README's test set-up; without it this raises, never skips).
    subprocess.run(["cargo", "build", "--release", "-p", "pherl", "--quiet"], cwd=ROOT, check=True, timeout=3600)
    built = _candidates()[1]
    assert _embedded_viewer_is_current(built, tmp), "the freshly built pherl does not inline viewer/index.html"
    return built


def run_pherl(pherl_bin, *args, check=True):
    r = subprocess.run([str(pherl_bin), *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    if check and r.returncode != 0:
        raise AssertionError(f"pherl {' '.join(map(str, args))} failed:\n{r.stdout}\n{r.stderr}")
    return r


class Recording:
    """A recording, its self-contained page, and its lines parsed."""

    def __init__(self, ndjson: Path, html: Path, stdout: str):
        self.ndjson = ndjson
        self.html = html
        self.stdout = stdout
        lines = [json.loads(line) for line in ndjson.read_text().splitlines()]
        self.header = lines[0]
        self.steps = [v for v in lines if v["type"] == "step"]
        self.end = lines[-1]


def record(pherl_bin, tmp: Path, name: str, config_text: str = None, config: Path = None, *extra) -> Recording:
    if config is None:
        config = tmp / f"{name}.yaml"
        config.write_text(config_text)
    ndjson, html = tmp / f"{name}.ndjson", tmp / f"{name}.html"
    r = run_pherl(pherl_bin, "record", config, *extra, "--out", ndjson)
    run_pherl(pherl_bin, "replay", ndjson, "--html", html)
    return Recording(ndjson, html, r.stdout)


@pytest.fixture(scope="session")
def highway(pherl_bin, tmp_path_factory) -> Recording:
    return record(pherl_bin, tmp_path_factory.mktemp("hw"), "highway", HIGHWAY, None, "--policy", "heuristic")


@pytest.fixture(scope="session")
def intersection(pherl_bin, tmp_path_factory) -> Recording:
    return record(
        pherl_bin,
        tmp_path_factory.mktemp("x"),
        "intersection",
        None,
        ROOT / "configs" / "intersection.yaml",
        "--policy",
        "heuristic",
        "--trial",
        "vehicles=20,depart_speed=15",
    )


@pytest.fixture(scope="session")
def browser():
    from playwright.sync_api import sync_playwright

    exe = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if not Path(exe).exists():
        pytest.fail(f"no Chromium at {exe}: scripts/test installs Debian's (apt-get install -y chromium), or set CHROMIUM")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    """A fresh page (1280×900) that fails the test on any uncaught page error."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.page_errors = errors
    yield pg
    ctx.close()
    assert not errors, f"errors in the page: {errors}"


def wait_loaded(pg):
    """Waits until the viewer has shown a recording or an error; returns the error (or None)."""
    pg.wait_for_function("window.pherl && (window.pherl.ready || window.pherl.error)")
    return pg.evaluate("window.pherl.error")
