"""The built wheel as a new user gets it: installed with pip into a fresh venv whose
PATH has no Rust toolchain, then the README's Python snippets run from an empty
temporary directory (shipped configs by name, Gymnasium ids, frames, recording and the
viewer page), and the command line through ``pherl`` and ``python -m pherl``.

The wheel is ``$PHERL_WHEEL``, else the one ``scripts/test`` builds
(``target/wheels/pherl-*.whl``); there must be exactly one."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pherl_cases import ROOT

TOOLS = ("cargo", "rustc", "rustup", "maturin")


def the_wheel():
    if os.environ.get("PHERL_WHEEL"):
        return Path(os.environ["PHERL_WHEEL"])
    found = sorted((ROOT / "target" / "wheels").glob("pherl-*.whl"))
    if len(found) != 1:
        pytest.fail(f"expected one wheel in target/wheels (scripts/test builds it) or PHERL_WHEEL, found {found}")
    return found[0]


def readme_snippets():
    """The ```python blocks of the README's "pherl from Python" and "Watching a run"."""
    text = (ROOT / "README.md").read_text()
    start = text.index("## pherl from Python")
    end = text.index("## Development")
    return re.findall(r"```python\n(.*?)```", text[start:end], re.S)


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    wheel = the_wheel()
    assert re.search(r"-cp39-abi3-", wheel.name), f"not an abi3 wheel: {wheel.name}"
    root = tmp_path_factory.mktemp("wheel-venv")
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True)
    bindir = root / "venv" / "bin"
    # PATH: the venv, then the system's directories without any Rust tool.
    dirs = [d for d in os.environ.get("PATH", "").split(os.pathsep) if d]
    dirs = [d for d in dirs if not any((Path(d) / t).exists() for t in TOOLS)]
    dirs = [d for d in dirs if Path(d).resolve() != Path(sys.executable).parent.resolve()]
    path = os.pathsep.join([str(bindir), *dirs])
    # The filter above is what this test relies on: no Rust tool may be reachable.
    reachable = [t for t in TOOLS if shutil.which(t, path=path)]
    assert not reachable, f"{reachable} on the test venv's PATH"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "CARGO", "RUSTUP", "VIRTUAL_ENV"))}
    env.update(PATH=path, HOME=os.environ.get("HOME", str(root)), PYTHONNOUSERSITE="1")
    t0 = time.monotonic()
    subprocess.run(
        [str(bindir / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q",
         "--only-binary", ":all:", f"{wheel}[gymnasium]"],
        check=True, env=env, cwd=root,
    )
    seconds = time.monotonic() - t0
    # pherl's wheel alone, its dependencies in place: what the wheel itself costs.
    t0 = time.monotonic()
    subprocess.run(
        [str(bindir / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q",
         "--force-reinstall", "--no-deps", str(wheel)],
        check=True, env=env, cwd=root,
    )
    alone = time.monotonic() - t0
    print(f"pip install of {wheel.name}: {seconds:.1f} s with numpy and gymnasium, {alone:.1f} s alone")
    # A wheel needs no build: seconds, even on a loaded 2-core machine.
    assert seconds < 120 and alone < 60, f"pip install took {seconds:.0f} s ({alone:.0f} s alone)"
    work = root / "work"
    work.mkdir()
    return bindir, env, work


def run(cmd, venv, **kw):
    bindir, env, work = venv
    return subprocess.run(cmd, env=env, cwd=work, capture_output=True, text=True, timeout=600, **kw)


def test_the_package_comes_from_the_wheel_not_the_checkout(venv):
    bindir = venv[0]
    r = run([str(bindir / "python"), "-c", "import pherl; print(pherl.__file__)"], venv)
    assert r.returncode == 0, r.stderr
    assert str(bindir.parent) in r.stdout and str(ROOT / "python") not in r.stdout


@pytest.mark.parametrize("n", range(len(readme_snippets())))
def test_readme_snippet_runs_from_an_empty_directory(venv, n):
    bindir, _, work = venv
    code = readme_snippets()[n]
    r = run([str(bindir / "python"), "-c", code], venv)
    assert r.returncode == 0, f"README snippet {n}:\n{code}\n{r.stderr}"


def test_the_readme_has_the_snippets_this_test_runs():
    joined = "\n".join(readme_snippets())
    for needle in ('pherl.VecEnv("highway"', 'gymnasium.make("pherl/Highway-v0"', "pherl.record(", "pherl.replay_html("):
        assert needle in joined, needle


def test_the_command_line_is_in_the_wheel(venv):
    bindir, _, work = venv
    for cmd in ([str(bindir / "pherl"), "--version"], [str(bindir / "python"), "-m", "pherl", "--version"]):
        r = run(cmd, venv)
        assert r.returncode == 0 and r.stdout.startswith("pherl "), (cmd, r.stdout, r.stderr)
    r = run([str(bindir / "pherl"), "eval", "nope.yaml", "--policy", "heuristic"], venv)
    assert r.returncode == 1 and r.stderr.startswith("error:") and "nope.yaml" in r.stderr, r.stderr
    r = run([str(bindir / "pherl"), "frobnicate"], venv)
    assert r.returncode == 2 and "unrecognized subcommand" in r.stderr, r.stderr
    # A shipped config, by its path in the package, through `python -m pherl`.
    r = run(
        [str(bindir / "python"), "-c",
         "import subprocess, sys, pherl; sys.exit(subprocess.call([sys.executable, '-m', 'pherl', "
         "'record', pherl.config_path('highway'), '--policy', 'builtin', '--out', 'run.ndjson', "
         "'--html', 'run.html']))"],
        venv,
    )
    assert r.returncode == 0, r.stderr
    html = (work / "run.html").read_text()
    assert html.startswith("<!") and "pherl-replay/1" in html


def test_ctrl_c_stops_the_command_line(venv):
    """The command runs in Rust without the GIL; SIGINT must end it at once, as it ends
    the binary (Python's own handler would only run after the command returned)."""
    import signal

    bindir, env, work = venv
    code = "import pherl; print(pherl.config_path('highway'))"
    cfg = run([str(bindir / "python"), "-c", code], venv).stdout.strip()
    p = subprocess.Popen([str(bindir / "pherl"), "train", cfg, "--out", str(work / "train")],
                         env=env, cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        time.sleep(2.0)
        assert p.poll() is None, p.stderr.read()
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=20)
        assert rc == -signal.SIGINT and time.monotonic() - t0 < 5, rc
    finally:
        if p.poll() is None:
            p.kill()
