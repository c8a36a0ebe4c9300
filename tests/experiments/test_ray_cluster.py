"""A Ray cluster the user started (two nodes on this machine's loopback, token authentication from
the user's token file): `--address` joins it, sweeps and benchmarks give the process pool's rows
from both nodes, a lost node costs nothing, Ctrl-C stops the work, a mismatched node is refused."""

from __future__ import annotations

import csv
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the fosc-mj[ray] extra (installed by make test)")
from ray.cluster_utils import Cluster  # noqa: E402

pytestmark = pytest.mark.slow

SWEEP = ["stress", "paper", "--samples", "8", "--duration-s", "3", "--controllers", "arc,lqr", "--quiet"]
BENCHMARK = ["benchmark", "paper", "--cases", "3", "--duration-s", "2", "--controllers", "arc,pid", "--quiet"]


@pytest.fixture(scope="module")
def cluster():
    """Two one-CPU nodes on 127.0.0.1, with a token of their own in a file (as `ray start` users
    keep it), sessions in a short private folder; the environment the CLI needs to join it."""
    folder = Path(tempfile.mkdtemp(prefix="fmr", dir="/tmp"))  # short: Ray's socket paths must fit 107 bytes
    token = folder / "token"
    token.write_text(secrets.token_hex(32))
    auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    saved = {k: os.environ.get(k) for k in (*auth, "RAY_AUTH_TOKEN")}
    os.environ.update(auth)
    os.environ.pop("RAY_AUTH_TOKEN", None)
    node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "temp_dir": str(folder / "r")}
    with pytest.MonkeyPatch.context() as patch:
        # not the machine's "current cluster" (/tmp/ray/ray_current_cluster, what address="auto" reads)
        patch.setattr(ray._private.utils, "write_ray_address", lambda *args, **kwargs: None)
        made = Cluster()
        try:
            made.add_node(**node, include_dashboard=False)
            made.add_node(**node)
            made.wait_for_nodes()
            env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")} | auth
            yield made, node, env
        finally:
            made.shutdown()
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
            shutil.rmtree(folder, ignore_errors=True)


def fosc(*args, cwd, env, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "fosc_mj", *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout
    )


def rows(path: Path, skip=("wall_time_s",)) -> list[dict]:
    """A table's rows without the columns that differ from run to run."""
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in skip} for row in csv.DictReader(f)]


def started_cli(args, cwd, env):
    """The CLI as a terminal starts it: Ctrl-C (SIGINT) not ignored, whatever this process inherited."""
    return subprocess.Popen(
        [sys.executable, "-m", "fosc_mj", *args], cwd=cwd, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip


def wait_for_rows(table: Path, count: int, process, deadline_s: float = 240.0) -> None:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end and process.poll() is None:
        if table.is_file() and len(table.read_text().splitlines()) > count:
            return
        time.sleep(0.2)
    raise AssertionError(f"{table} never held {count} rows (exit {process.poll()})")


def test_a_sweep_and_a_benchmark_on_a_two_node_cluster_give_the_process_pools_rows_from_both_nodes(
    cluster, tmp_path
):
    made, _, env = cluster
    for command, table in ((SWEEP, "stress_results.csv"), (BENCHMARK, "benchmark_results.csv")):
        pool = fosc(*command, "--out", "pool", "--workers", "2", cwd=tmp_path, env=env)
        joined = fosc(*command, "--out", "ray", "--backend", "ray", "--address", made.address, cwd=tmp_path, env=env)
        assert pool.returncode == 0 and joined.returncode == 0, (pool.stderr, joined.stderr)
        assert rows(tmp_path / "ray" / table) == rows(tmp_path / "pool" / table) != []
        placement = json.loads((tmp_path / "ray" / "ray_nodes.json").read_text())
        assert placement["address"] == made.address and len(placement["nodes"]) == 2, placement
        assert all(n["runs"] > 0 and n["address"] == "127.0.0.1" for n in placement["nodes"].values())
        assert sum(n["runs"] for n in placement["nodes"].values()) == len(rows(tmp_path / "pool" / table))
        assert not (tmp_path / "pool" / "ray_nodes.json").exists()
        shutil.rmtree(tmp_path / "ray"), shutil.rmtree(tmp_path / "pool")


def test_a_node_lost_mid_sweep_costs_no_row(cluster, tmp_path):
    made, node, env = cluster
    doomed = made.add_node(**node)
    made.wait_for_nodes()
    args = ["stress", "paper", "--samples", "12", "--duration-s", "6", "--controllers", "arc", "--quiet"]
    process = started_cli([*args, "--out", "ray", "--backend", "ray", "--address", made.address], tmp_path, env)
    wait_for_rows(tmp_path / "ray" / "stress_results.csv", 2, process)
    made.remove_node(doomed)  # its raylet and workers killed; Ray retries what ran there
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    pool = fosc(*args, "--out", "pool", "--workers", "2", cwd=tmp_path, env=env)
    assert rows(tmp_path / "ray" / "stress_results.csv") == rows(tmp_path / "pool" / "stress_results.csv")
    assert len(rows(tmp_path / "pool" / "stress_results.csv")) == 12, pool.stderr


def running_tasks() -> list[str]:
    """Ray workers of this machine that are running a task now (a worker's title names its task)."""
    titles = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.splitlines()
    return [t for t in titles if t.startswith("ray::placed")]


def test_ctrl_c_stops_the_client_and_its_tasks_and_resume_completes_the_sweep(cluster, tmp_path):
    made, _, env = cluster
    # 300 runs of 60 s, about 0.3 s each: the Ctrl-C lands well inside the sweep
    args = ["stress", "paper", "--samples", "300", "--duration-s", "60", "--controllers", "arc", "--out", "out",
            "--backend", "ray", "--address", made.address]  # fmt: skip
    process = started_cli(args, tmp_path, env)
    table = tmp_path / "out" / "stress_results.csv"
    wait_for_rows(table, 2, process)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=5)
    assert process.returncode == 130 and "interrupted after" in out and "use --resume" in out, (out, err)
    kept = rows(table)
    assert 2 <= len(kept) < 300
    deadline = time.monotonic() + 5
    while running_tasks() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert running_tasks() == []
    resumed = fosc(*args, "--resume", "--quiet", cwd=tmp_path, env=env, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert rows(table)[: len(kept)] == kept and len(rows(table)) == 300


def test_a_node_with_another_compiled_loop_is_refused_in_one_line_before_any_run(cluster, tmp_path):
    made, node, env = cluster
    saved = os.environ.get("CC")
    os.environ["CC"] = f"{shutil.which('cc') or 'gcc'} -w"  # another compiler command: another native fingerprint
    try:
        odd = made.add_node(**node)  # its raylet and workers inherit this environment
    finally:
        os.environ.pop("CC") if saved is None else os.environ.__setitem__("CC", saved)
    made.wait_for_nodes()
    try:
        done = fosc(*SWEEP, "--out", "out", "--backend", "ray", "--address", made.address, cwd=tmp_path, env=env)
    finally:
        made.remove_node(odd)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "runs another fosc-mj: native" in done.stderr and "(here " in done.stderr, done.stderr
    table = tmp_path / "out" / "stress_results.csv"
    assert not table.is_file() or rows(table) == []


def test_an_address_where_no_ray_answers_is_one_line(tmp_path):
    import socket

    with socket.socket() as listener:  # something listens, but it is not Ray: it never answers
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        address = f"127.0.0.1:{listener.getsockname()[1]}"
        args = [*SWEEP, "--out", "out", "--backend", "ray", "--address", address]
        done = fosc(*args, cwd=tmp_path, env=dict(os.environ))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert f"the Ray cluster at {address} does not answer" in done.stderr and "nothing ran" in done.stderr


def test_a_client_without_the_clusters_token_is_refused_in_one_line(cluster, tmp_path):
    made, _, env = cluster
    wrong = tmp_path / "wrong_token"
    wrong.write_text(secrets.token_hex(32))
    done = fosc(*SWEEP, "--out", "out", "--backend", "ray", "--address", made.address, cwd=tmp_path,
                env={**env, "RAY_AUTH_TOKEN_PATH": str(wrong)}, timeout=60)  # fmt: skip
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert f"cannot join the Ray cluster at {made.address}: it refused this machine's token" in done.stderr
    assert "RAY_AUTH_TOKEN_PATH" in done.stderr and "nothing ran" in done.stderr
