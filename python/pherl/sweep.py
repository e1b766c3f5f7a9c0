"""``python -m pherl.sweep FILE [--out DIR] --ray ADDRESS``: a pherl sweep on a Ray cluster.

The same sweep file, cells and layout of results as ``pherl sweep FILE --out DIR`` on one
machine (see that command and ``configs/sweep-quick.yaml``): every unfinished cell runs as
a Ray task (one CPU each) that runs the cell into a folder of its worker's own and sends
the folder's files back; the driver writes them into ``DIR/cells/<id>/`` (the marker
``cell.json`` last, so a cell is finished only once all of it is here) and, when every
cell is finished, writes the summary (``sweep.csv``, ``sweep.md``, ``plots/``) with the
same native code as the local run. Resumable: finished cells are not submitted again.

Ray is an optional dependency: ``pip install 'pherl[ray]'``. Without ``--ray`` the cells
run here, one after the other, through the same native functions (for machines without
the ``pherl`` binary).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

from . import _pherl

LOCK_FILE = ".pherl.lock"
CONNECT_TIMEOUT_S = 5.0


class SweepError(Exception):
    """A sweep that cannot run: bad input, an unreachable cluster, a failed cell."""


def _lock(out: Path):
    """Holds ``OUT/.pherl.lock`` as ``pherl sweep`` does (flock): one process per folder."""
    out.mkdir(parents=True, exist_ok=True)
    f = open(out / LOCK_FILE, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "another process"
        f.close()
        raise SweepError(f"{out} is in use by {holder}; wait for it or use another --out")
    f.seek(0)
    f.truncate()
    f.write(f"pid {os.getpid()} python -m pherl.sweep\n")
    f.flush()
    return f


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _files_of(root: Path) -> dict[str, bytes]:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            out[p.relative_to(root).as_posix()] = p.read_bytes()
    return out


def run_cell_files(cell: dict, threads: int = 1) -> dict[str, bytes]:
    """Runs one cell of a plan in a temporary folder; returns its files (path -> bytes)."""
    with tempfile.TemporaryDirectory(prefix=f"pherl-cell-{cell['id']}-") as tmp:
        _pherl.sweep_run_cell(cell["id"], cell["label"], cell["config_yaml"], tmp, threads)
        return _files_of(Path(tmp))


def _cell_on_ray(cell: dict) -> tuple[str, dict[str, bytes]]:
    """A Ray task: the node it ran on and the cell's files."""
    import ray  # noqa: PLC0415

    return ray.get_runtime_context().get_node_id(), run_cell_files(cell)


def store_cell(out: Path, cell_id: str, files: dict[str, bytes]) -> None:
    """Writes a cell's files into ``out/cells/<id>/``, the marker last."""
    marker = _pherl.sweep_cell_record()
    if marker not in files:
        raise SweepError(f"cell {cell_id}: the worker sent no {marker}; the cell did not finish")
    root = out / "cells" / cell_id
    for rel, data in files.items():
        if rel != marker:
            _write_atomic(root / rel, data)
    _write_atomic(root / marker, files[marker])


def check_address(address: str) -> None:
    """Fails clearly, within a few seconds, when nothing answers at ``HOST:PORT``."""
    host, sep, port = address.rpartition(":")
    if address.startswith("ray://"):
        host, sep, port = address[len("ray://"):].rpartition(":")
    if not sep or not host or not port.isdigit():
        raise SweepError(f"--ray {address!r}: give the head's HOST:PORT (e.g. 127.0.0.1:6379)")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as e:
        raise SweepError(
            f"--ray {address}: no Ray cluster answers there ({e}); start one with "
            f"`ray start --head --port {port}` or check the address"
        ) from None


def _is_loopback(address: str) -> bool:
    host = address.removeprefix("ray://").rpartition(":")[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _import_ray(address: str | None = None):
    if address is not None and _is_loopback(address):
        # Ray on Linux replaces a loopback address by the machine's outward IP (for
        # multi-machine clusters); a cluster bound to 127.0.0.1 is then out of reach.
        # This switch keeps loopback as it is (it only affects address resolution in a
        # driver, which starts no node).
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray  # noqa: PLC0415
    except ImportError:
        raise SweepError(
            "--ray needs Ray, an optional dependency of pherl: pip install 'pherl[ray]'"
        ) from None
    return ray


def run(file: str, out: str | None = None, ray_address: str | None = None, log=print) -> dict:
    """Runs the sweep ``file`` into ``out`` (on Ray at ``ray_address``, else here); returns
    the summary's files (``csv``, ``markdown``, ``plots``, ``best``)."""
    t0 = time.monotonic()
    if ray_address is not None:
        # Before anything is written: Ray is there and the cluster answers.
        _import_ray(ray_address)
        check_address(ray_address)
    plan = _pherl.sweep_plan(file, out)
    out_dir = Path(plan["out"])
    cells = plan["cells"]
    lock = _lock(out_dir)
    try:
        pending = [c for c in cells if not c["done"]]
        log(f"sweep: {len(cells)} cells, {len(cells) - len(pending)} finished before, {len(pending)} to run")
        if pending and ray_address is not None:
            _run_on_ray(pending, out_dir, ray_address, len(cells), log)
        else:
            for k, cell in enumerate(pending):
                store_cell(out_dir, cell["id"], run_cell_files(cell))
                log(f"[{len(cells) - len(pending) + k + 1}/{len(cells)}] cell {cell['id']} ({cell['label']})")
        summary = _pherl.sweep_summarize(file, str(out_dir))
    finally:
        lock.close()
    log(
        f"{len(cells)} cells ({len(pending)} computed now, {len(cells) - len(pending)} finished before) "
        f"in {time.monotonic() - t0:.1f} s"
    )
    return summary


def _run_on_ray(pending: list, out_dir: Path, address: str, total: int, log) -> None:
    ray = _import_ray(address)
    ray.init(address=address, log_to_driver=False, logging_level="ERROR")
    try:
        task = ray.remote(num_cpus=1, max_retries=1)(_cell_on_ray)
        refs = {task.remote(c): c for c in pending}
        done = total - len(pending)
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                cell = refs.pop(ref)
                try:
                    node, files = ray.get(ref)
                except Exception as e:  # a worker's error, re-raised by Ray
                    for r in refs:
                        ray.cancel(r)
                    raise SweepError(f"cell {cell['id']} ({cell['label']}) failed on the cluster: {e}") from None
                store_cell(out_dir, cell["id"], files)
                done += 1
                log(f"[{done}/{total}] cell {cell['id']} ({cell['label']}) on Ray node {node[:12]}")
    finally:
        ray.shutdown()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pherl.sweep", description=__doc__.splitlines()[0])
    p.add_argument("file", help="the sweep file (YAML)")
    p.add_argument("--out", help="output folder (default: the file's `output`)")
    p.add_argument("--ray", metavar="ADDRESS", help="the Ray head's HOST:PORT; without it the cells run here")
    a = p.parse_args(argv)
    try:
        s = run(a.file, a.out, a.ray)
    except (SweepError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(Path(s["markdown"]).read_text())
    print(f"summary: {s['markdown']}, {s['csv']}\nplots: {len(s['plots'])} files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
