"""Tuning on a PostgreSQL server shared by several workers, tested for real: Debian's PostgreSQL
started in a private temporary folder, listening on a Unix socket only (no TCP port), run as the
`postgres` user where the suite runs as root. Skipped with one line where no PostgreSQL is installed
(`.ci/run` installs Debian's `postgresql`)."""

from __future__ import annotations

import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")
pytest.importorskip("psycopg", reason="psycopg (the fosc-mj[cluster] extra) is not installed")

BINARIES = sorted(glob.glob("/usr/lib/postgresql/*/bin"))
ENV = {**os.environ, "RERUN_ANALYTICS": "0"}
ARGS = ["tune", "pid", "--training", "0", "--duration-s", "0.2", "--stiction", "soft", "--quiet"]


def _as_postgres(cmd: list[str]) -> list[str]:
    """`cmd` as the postgres user where this runs as root (PostgreSQL refuses to run as root)."""
    return ["runuser", "-u", "postgres", "--", *cmd] if os.geteuid() == 0 else cmd


@pytest.fixture(scope="module")
def server():
    """A private PostgreSQL: the URL of its database `fosc`, reached through its Unix socket."""
    if not BINARIES or shutil.which("runuser") is None and os.geteuid() == 0:
        pytest.skip("no PostgreSQL server installed (Debian: apt-get install postgresql)")
    bin_dir = Path(BINARIES[-1])
    # a folder of its own in the system's temporary folder: pytest's (0700, root's) is closed to postgres
    root = Path(tempfile.mkdtemp(prefix="fosc-mj-pg-"))
    data, sockets = root / "data", root / "sockets"
    sockets.mkdir()
    if os.geteuid() == 0:
        shutil.chown(root, "postgres")
        shutil.chown(sockets, "postgres")
        root.chmod(0o700)
    run = dict(check=True, capture_output=True, text=True, timeout=120)
    subprocess.run(_as_postgres([str(bin_dir / "initdb"), "-D", str(data), "--auth=trust", "-U", "postgres"]), **run)
    port = "54329"
    options = f"-c listen_addresses='' -k {sockets} -p {port}"  # a Unix socket only
    # the server's output to a log file: a server holding the pipes of `run` would never let it return
    start = [str(bin_dir / "pg_ctl"), "-D", str(data), "-o", options, "-l", str(root / "server.log"), "-w", "start"]
    try:
        subprocess.run(_as_postgres(start), **run)
        subprocess.run(
            _as_postgres([str(bin_dir / "createdb"), "-h", str(sockets), "-p", port, "-U", "postgres", "fosc"]), **run
        )
        yield f"postgresql://postgres@/fosc?host={sockets}&port={port}"
    finally:
        subprocess.run(_as_postgres([str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"]), **run)
        shutil.rmtree(root, ignore_errors=True)


def _tune(*extra: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "fosc_mj", *ARGS, *extra],
        cwd=cwd,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def _finish(proc: subprocess.Popen) -> None:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err.decode()


@pytest.mark.slow
def test_two_workers_share_one_study_and_a_resume_after_kill_9_goes_on(server, tmp_path):
    url = server
    _finish(_tune("--trials", "4", "--storage", url, "--study", "shared", "--output", "a.toml", cwd=tmp_path))
    resume = ("--storage", url, "--study", "shared", "--resume")
    workers = [_tune("--trials", "5", *resume, cwd=tmp_path) for _ in range(2)]  # two processes at once
    for proc in workers:
        _finish(proc)
    study = optuna.load_study(study_name="shared", storage=url)
    numbers = [t.number for t in study.trials]
    assert len(numbers) == 14 and sorted(numbers) == list(range(14))  # each number once, none lost

    # the best trial's stored cases re-run to the same metrics
    best = min((t for t in study.trials if t.value is not None), key=lambda t: t.value)
    _finish(_tune("--trials", "1", *resume, "--output", "b.toml", cwd=tmp_path))
    run = subprocess.run(
        [sys.executable, "-m", "fosc_mj", "run", "b.toml", "--json", "--duration-s", "0.2"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300,
    )
    finished = [t for t in optuna.load_study(study_name="shared", storage=url).trials if t.value is not None]
    best = min(finished, key=lambda t: t.value)
    metrics = json.loads(run.stdout)
    stored = best.user_attrs["cases"]["paper/soft"]
    assert (metrics["e_rms_m"], metrics["e_final_max_m"]) == (stored["e_rms_m"], stored["e_final_max_m"])
    assert best.value == stored["e_rms_m"] + stored["e_final_max_m"]  # one case: the worst is it

    # a worker killed outright: the study stays readable and the next resume adds its trials
    killed = _tune("--trials", "50", "--storage", url, "--study", "shared", "--resume", cwd=tmp_path)
    before = len(optuna.load_study(study_name="shared", storage=url).trials)
    deadline = time.monotonic() + 120
    while len(optuna.load_study(study_name="shared", storage=url).trials) < before + 3 and time.monotonic() < deadline:
        time.sleep(0.5)
    killed.send_signal(signal.SIGKILL)
    killed.communicate(timeout=30)
    grown = len(optuna.load_study(study_name="shared", storage=url).trials)
    _finish(_tune("--trials", "2", "--storage", url, "--study", "shared", "--resume", cwd=tmp_path))
    trials = optuna.load_study(study_name="shared", storage=url).trials
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(trials) >= grown + 2 and len(complete) >= grown - 1
    assert sorted(t.number for t in trials) == list(range(len(trials)))


@pytest.mark.slow
@pytest.mark.parametrize("form", ["userinfo", "password=", "passfile=", "sslpassword="])
def test_the_url_is_shown_without_its_credentials(server, tmp_path, form):
    """On the terminal, in the fragment and in every file the study writes, in each form a
    credential takes in a libpq URL."""
    if form == "userinfo":
        url, shown = server.replace("postgres@", "postgres:s3cret@"), "postgres:***@"
    else:
        url, shown = f"{server}&{form}{'/no/such/s3cret.pgpass' if form == 'passfile=' else 's3cret'}", f"{form}***"
    done = subprocess.run(
        [sys.executable, "-m", "fosc_mj", *ARGS[:-1], "--trials", "1", "--storage", url, "--study", f"p_{form[:-1]}"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "s3cret" not in done.stdout + done.stderr and shown in done.stdout
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written and not [p for p in written if b"s3cret" in p.read_bytes()]
