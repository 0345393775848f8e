"""suture build on Dask (a LocalCluster, and a scheduler with two workers started here), and
killed builds: the same outputs and cache entries as the local pool, whatever was killed."""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from suture.pipeline.build.cache import MANIFEST
from suture.pipeline.build.inputs import asset_names, discover, input_bytes, source

from tests.build_inputs import SUTURE, left_running, make_inputs, suture, tree_digest

pytestmark = pytest.mark.slow
SMALL = ("torus.glb", "capsule", "no_uv.obj")  # with 4 boxes: the killed builds' inputs


def build(root: Path, *args: str, out: str = "out"):
    r = suture("build", "--json", "-o", out, *args, cwd=root)
    return r, (json.loads(r.out) if r.out.strip().startswith("{") else None)


def outputs(root: Path, out: str = "out") -> dict[str, str]:
    """Every output file's digest (logs out: they carry timings)."""
    return tree_digest(root / out, skip=("logs/",))


def cache_entries(root: Path, out: str = "out") -> dict[str, str]:
    cache = root / out / ".suture-cache"
    return tree_digest(cache / "entries") | {"objects": str(sorted(tree_digest(cache / "objects")))}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The fixtures and 10 boxes built by the local pool: (root, outputs, cache entries)."""
    root = make_inputs(tmp_path_factory.mktemp("farm"))
    r, _ = build(root, "-j", "2")
    assert r.code == 0, r.err
    return root, outputs(root), cache_entries(root)


def test_a_local_cluster_builds_the_same_outputs_and_cache(reference):
    root, want, entries = reference
    r, summary = build(root, "--dask-local", "2", out="dask")
    assert r.code == 0, r.err
    assert summary["executor"] == "dask LocalCluster 2" and summary["failed"] == []
    assert outputs(root, "dask") == want and len(want) > 100
    assert cache_entries(root, "dask") == entries


def test_a_local_cluster_build_beside_a_dashboard_on_8787_prints_nothing(tmp_path):
    """Another cluster's dashboard holding port 8787 is no concern of this build's stderr."""
    root = make_inputs(tmp_path, fixtures=("torus.glb",), boxes=0)
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            held.bind(("0.0.0.0", 8787))
        except OSError:
            pass  # already held by someone else: the same situation
        held.listen()
        r = suture(
            "build", "--quiet", "--dask-local", "1", "-o", "out", "fixtures/torus.glb", cwd=root
        )
    assert r.code == 0, r.err
    assert r.err == ""
    assert (root / "out" / "fixtures" / "torus" / "torus.glb").is_file()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)


def test_a_scheduler_and_two_workers_build_the_same_even_when_one_is_killed(reference, tmp_path):
    root, want, entries = reference
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], tmp_path / "scheduler.log")]  # fmt: skip
    try:
        for i in range(2):
            cmd = [dask, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--name", f"w{i}"]  # fmt: skip
            procs.append(_start(cmd, tmp_path / f"worker{i}.log"))
        b = subprocess.Popen([str(SUTURE), "build", "--json", "-o", "sched", "--scheduler", address],
                             cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
        entries_dir = root / "sched" / ".suture-cache" / "entries"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(entries_dir.rglob("*.json"))) < 20:
            time.sleep(0.2)
        assert b.poll() is None, b.communicate()
        _stop(procs[1])  # a worker lost mid-build: Dask reruns its tasks on the other
        out, err = b.communicate(timeout=600)
        assert b.returncode == 0, err
        summary = json.loads(out)
        assert summary["failed"] == [] and summary["executor"] == f"dask {address}"
        assert outputs(root, "sched") == want
        assert cache_entries(root, "sched") == entries
    finally:
        for p in procs:
            _stop(p)


def test_a_build_killed_at_random_points_resumes_to_the_same_outputs(tmp_path):
    root = make_inputs(tmp_path / "in", fixtures=SMALL, boxes=4)
    r, _ = build(root, "-j", "2", out="whole")
    assert r.code == 0, r.err
    want = outputs(root, "whole")
    rng = random.Random(17)
    for attempt in range(5):
        p = subprocess.Popen([str(SUTURE), "build", "-q", "-j", "2", "-o", "killed"], cwd=root, start_new_session=True)  # fmt: skip
        time.sleep(rng.uniform(0.5, 6.0))
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        for manifest in (root / "killed").rglob(MANIFEST):  # each output folder there is complete
            name = manifest.parent.relative_to(root / "killed").as_posix() + "/"
            there = {k: v for k, v in outputs(root, "killed").items() if k.startswith(name)}
            assert there == {k: v for k, v in want.items() if k.startswith(name)}, (
                f"try {attempt}: {name}"
            )
    r, summary = build(root, "-j", "2", out="killed")
    assert r.code == 0, r.err
    assert outputs(root, "killed") == want


def test_ctrl_c_stops_a_build_cleanly_and_the_next_run_resumes(tmp_path):
    root = make_inputs(tmp_path / "in", fixtures=SMALL, boxes=4)
    r, _ = build(root, "-j", "2", out="whole")
    assert r.code == 0, r.err
    want = outputs(root, "whole")
    p = subprocess.Popen([str(SUTURE), "build", "-j", "2", "-o", "stopped"], cwd=root, start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    entries = root / "stopped" / ".suture-cache" / "entries"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(entries.rglob("*.json"))) < 8:
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the build and its workers
    _, err = p.communicate(timeout=120)
    assert (p.returncode, err.splitlines()[-1]) == (130, "suture: interrupted")
    staged = [q for q in (root / "stopped").rglob(".*") if ".stage-" in q.name]
    assert staged == []  # no half-written folder left
    for manifest in (root / "stopped").rglob(MANIFEST):  # each output folder there is complete
        name = manifest.parent.relative_to(root / "stopped").as_posix() + "/"
        there = {k: v for k, v in outputs(root, "stopped").items() if k.startswith(name)}
        assert there == {k: v for k, v in want.items() if k.startswith(name)}, name
    r, summary = build(root, "-j", "2", out="stopped")
    assert r.code == 0 and summary["cached"] >= 8
    assert outputs(root, "stopped") == want


def test_a_local_cluster_build_tells_the_display_of_every_plan_and_stage(tmp_path):
    """The whole graph goes to Dask at once: the display still hears, per asset, the stages that
    will run (when its plan is back) and the end of each of them."""
    from suture.pipeline.build import load_config
    from suture.pipeline.build.stage import build as run_build

    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=1)
    events: list[dict] = []
    result = run_build(load_config(cwd=root, dask_local=1), events.append)
    assert result.failed == () and result.ran == 6 + 6 + 7
    planned = {e["asset"]: e["stages"] for e in events if e["event"] == "planned"}
    done: dict[str, list[str]] = {}
    for e in events:
        if e["event"] == "done":
            done.setdefault(e["asset"], []).append(e["stage"])
    assert planned.keys() == done.keys() == {"fixtures/torus", "fixtures/no_uv", "generated/box0"}
    for name, stages in planned.items():
        assert sorted(done[name]) == sorted(stages) and len(stages) == (7 if name.startswith("generated/") else 6)  # fmt: skip
    # the assets started in the local pool's order, the largest first (Dask's own order, without
    # the priorities, started the last given first)
    paths = discover(("fixtures/*", "generated/*.obj"), root)
    sizes = {
        n: input_bytes(source(p, n)) for p, n in zip(paths, asset_names(paths, root), strict=True)
    }
    assert [e["asset"] for e in events if e["event"] == "planned"] == sorted(
        sizes, key=lambda n: (-sizes[n], n)
    )


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads /proc")
def test_nothing_a_local_cluster_build_started_runs_on_once_it_has_exited(tmp_path):
    """The LocalCluster's workers and their fork server end with the build (the server, left to
    itself, outlived it by its interpreter's teardown)."""
    root = make_inputs(tmp_path, fixtures=("torus.glb",), boxes=1)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    assert left_running(root, "--dask-local", "2", "--json", tmp=tmp) == []
    assert sorted(p.name for p in tmp.iterdir() if p.name.startswith("suture-")) == []
    assert len(list((root / "out").glob("*/*/.suture-build.json"))) == 2


CLIENT_MODULES = """
import sys
from pathlib import Path
from suture.pipeline.build import load_config
from suture.pipeline.build.stage import build

if __name__ == "__main__":
    result = build(load_config(cwd=Path(sys.argv[1]), dask_local=1))
    assert result.failed == () and result.ran == 6 + 7, result
    print(" ".join(sorted(m for m in sys.modules if m.startswith("suture.pipeline.") and m.split(".")[2] not in ("build", "core"))))
    print("trimesh" in sys.modules)
"""


def test_a_local_cluster_build_never_imports_the_stages_in_this_process(tmp_path):
    """The plans stay on the workers: this process, whose thread also runs the LocalCluster's
    scheduler, gets back only each asset's stages to run and outcome, so it never imports a stage
    library (the scheduler stood still while it did, close to a second on the first plan back)."""
    root = make_inputs(tmp_path / "in", fixtures=("torus.glb",), boxes=1)
    script = tmp_path / "client.py"
    script.write_text(CLIENT_MODULES)
    p = subprocess.run([sys.executable, str(script), str(root)], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.splitlines() == ["", "False"]


def test_a_killed_worker_ends_the_build_in_one_line_and_the_next_run_resumes(tmp_path):
    """A local pool's worker killed mid-build (the out-of-memory killer, a signal): the build ends
    at once with one line saying so (exit 4), never hangs, and the next run finishes the rest."""
    root = make_inputs(tmp_path / "in", fixtures=SMALL, boxes=4)
    r, _ = build(root, "-j", "2", out="whole")
    assert r.code == 0, r.err
    p = subprocess.Popen([str(SUTURE), "build", "-j", "2", "-o", "lost"], cwd=root, start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    entries = root / "lost" / ".suture-cache" / "entries"
    deadline = time.monotonic() + 120
    workers: list[str] = []
    while time.monotonic() < deadline and not (workers and list(entries.rglob("*.json"))):
        time.sleep(0.05)
        servers = subprocess.run(["pgrep", "-f", "-s", str(p.pid), "forkserver import main"],
                                 capture_output=True, text=True).stdout.split()  # fmt: skip
        workers = [w for s in servers for w in subprocess.run(["pgrep", "-P", s], capture_output=True, text=True).stdout.split()]  # fmt: skip
    os.kill(int(workers[0]), signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 4 and len(err.splitlines()) == 1, err
    assert "a build worker process ended abruptly (killed, or out of memory?) with " in err
    assert err.rstrip().endswith("run the build again to resume")
    r, _ = build(root, "-j", "2", out="lost")
    assert r.code == 0, r.err
    assert outputs(root, "lost") == outputs(root, "whole")
