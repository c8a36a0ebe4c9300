"""Recordings hold exactly the simulation buffers, a blueprint and provenance; nothing is lost."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import Scenario
from fosc_mj.viz import readback
from tests.support import ENV, RERUN


def rrd(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(RERUN), "rrd", *args], capture_output=True, text=True, env=ENV, timeout=120)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    run = run_scenario(Scenario().replace(duration_s=2.0))
    path = run.save_recording(tmp_path_factory.mktemp("rec") / "run.rrd")
    return run, path


def test_recorded_series_equal_the_simulation_buffers_exactly(recorded):
    run, path = recorded
    r = run.result
    entities = ["/tracking/position", "/tracking/error", "/control/voltage", "/adaptation/theta_hat", "/lyapunov/V4"]
    back = readback.read(path, entities)
    t, position = back.series["/tracking/position"]
    np.testing.assert_allclose(t, r.t_s, rtol=0, atol=1e-9)  # the timeline is stored in nanoseconds
    # lengths in mm, as the PNGs draw them: the buffers times 1000, the same rounding
    np.testing.assert_array_equal(position, 1e3 * np.column_stack([r.ref[:, 0], r.x[:, 0], r.x[:, 2]]))
    np.testing.assert_array_equal(back.series["/tracking/error"][1][:, 0], 1e3 * r.tracking_error_m)
    assert back.names["/tracking/position"] == ["y_d [mm]", "y1 [mm]", "y2 [mm]"]
    np.testing.assert_array_equal(back.series["/control/voltage"][1], np.column_stack([r.u_v, r.u_command_v]))
    np.testing.assert_array_equal(back.series["/adaptation/theta_hat"][1], r.signals[:, -6:])
    v4 = back.series["/lyapunov/V4"][1]
    np.testing.assert_array_equal(v4[:, 0], r.signal("V4"))
    assert np.all(np.isfinite(v4[:, 1]))  # Theorem 1's bound drawn beside V4


def test_provenance_properties_describe_the_run(recorded):
    run, path = recorded
    props = readback.read(path).properties
    assert props["plant:mass_cart1_kg"] == 1.039
    assert props["scenario:controller"] == "arc"
    assert props["metrics:e_rms_m"] == run.metrics.e_rms_m
    assert "kernels: " in props["versions:blas_numpy"]  # the BLAS and the kernels it chose for this CPU
    for key in ("versions:fosc_mj", "versions:mujoco", "versions:rerun_sdk", "gains:k1", "engine:integrator"):
        assert key in props
    assert json.loads(props["scenario:json"])["scenario"]["duration_s"] == 2.0


def test_the_file_verifies_and_carries_its_blueprint(recorded):
    _, path = recorded
    assert rrd("verify", str(path)).returncode == 0
    stats = rrd("stats", str(path)).stdout
    assert "/viewport" in stats and "/container/" in stats


def test_from_recording_reproduces_the_metrics_exactly(recorded, tmp_path):
    run, path = recorded
    out = tmp_path / "again.json"
    cmd = [sys.executable, "-m", "fosc_mj", "run", "--from-recording", str(path), "--metrics", str(out), "--quiet"]
    subprocess.run(cmd, check=True, env=ENV, timeout=300)
    again = json.loads(out.read_text())
    for key, value in run.metrics.to_dict().items():
        if key != "wall_time_s":
            assert again[key] == value, key


@pytest.mark.parametrize(
    ("sig", "code", "native"),
    [(signal.SIGINT, 130, "1"), (signal.SIGTERM, 143, "1"), (signal.SIGINT, 130, "0")],
    ids=["sigint-native", "sigterm-native", "sigint-python"],
)
@pytest.mark.slow
def test_an_interrupted_run_leaves_a_valid_recording_up_to_the_interruption(tmp_path, sig, code, native):
    path = tmp_path / "long.rrd"
    cmd = [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "600", "--save", str(path)]
    env = ENV | {"FOSC_MJ_NATIVE": native}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    # the file grows, under a temporary name beside it, by one 10 s chunk at a time while the loop
    # runs: signal once the first is in
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()[1]
        growing = [p for p in tmp_path.glob(".long.*.tmp.rrd") if p.stat().st_size >= 200_000]
        if growing:
            break
        time.sleep(0.01)
    assert not path.exists()  # a reader never sees the recording half written
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "stopped: interrupted at t =" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.rrd"]  # moved into place, nothing left over
    assert rrd("verify", str(path)).returncode == 0
    t, position = readback.read(path, ["/tracking/position"]).series["/tracking/position"]
    assert 0.5 < t[-1] < 600.0 and np.all(np.isfinite(position))


def test_figures_from_a_run_and_from_its_recording_are_real_images(recorded, tmp_path):
    import matplotlib.image

    run, path = recorded
    direct = run.save_figure(tmp_path / "run.png")
    cmd = [sys.executable, "-m", "fosc_mj", "plot", str(path), "--out", str(tmp_path / "from_rrd.png")]
    subprocess.run(cmd, check=True, env=ENV, timeout=300, capture_output=True)
    for png in (direct, tmp_path / "from_rrd.png"):
        image = matplotlib.image.imread(png)
        from fosc_mj.viz import figures

        width, height = figures.SIZE_IN
        assert image.shape[:2] == (round(height * figures.DPI), round(width * figures.DPI))
        ink = (image[..., :3] < 0.5).any(axis=2).mean()  # dark pixels: axes, labels, curves
        assert 0.01 < ink < 0.5


def blueprint_views(path) -> dict[str, list[str]]:
    """The views of a recording's blueprint as the file stores them: display name -> the entity
    queries of its contents."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    names, queries = {}, {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        entity, batch = chunk.entity_path, chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names[entity] = batch.column("ViewBlueprint:display_name")[len(batch) - 1].as_py()[0]
        if "ViewContents:query" in batch.schema.names:
            queries[entity.removesuffix("/ViewContents")] = batch.column("ViewContents:query")[len(batch) - 1].as_py()
    return {name: queries.get(view, []) for view, name in names.items()}


def test_a_comparison_recording_draws_every_adaptive_controllers_estimates_beside_the_true_values(tmp_path):
    from fosc_mj import cli
    from fosc_mj.run.single import theta_reference
    from fosc_mj.scenario import SCENARIOS
    from fosc_mj.theta import THETA_NAMES
    from fosc_mj.viz.blueprint import THETA_VIEW

    path = tmp_path / "x.rrd"
    argv = ["compare", "paper", "--controllers", "arc,drc,diarc", "--duration-s", "0.5", "--save", str(path)]
    assert cli.main([*argv, "--quiet"]) == 0
    views = blueprint_views(path)
    # drc records theta_hat frozen at zero: not an adaptive run
    assert sorted(views[THETA_VIEW]) == sorted(
        ["/arc/adaptation/theta_hat", "/diarc/adaptation/theta_hat", "/arc/adaptation/true"]
    )
    assert views["z1, all"] == ["/arc/tracking/error", "/drc/tracking/error", "/diarc/tracking/error"]
    entities = ["/arc/adaptation/theta_hat", "/diarc/adaptation/theta_hat", "/arc/adaptation/true"]
    back = readback.read(path, entities).series
    scenario = SCENARIOS["paper"].replace(duration_s=0.5)
    for name in ("arc", "diarc"):
        run = run_scenario(scenario, name)
        theta = np.column_stack([run.result.signal(f"theta_hat_{n}") for n in THETA_NAMES])
        np.testing.assert_array_equal(back[f"/{name}/adaptation/theta_hat"][1], theta)
    true = back["/arc/adaptation/true"][1]
    np.testing.assert_array_equal(true, np.tile(theta_reference(scenario)["true"], (2, 1)))


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["sinusoid"], "SCENARIO"),
        (["--set", "arc.k1=3"], "--set"),
        (["--effect", "encoder", "--seed", "2"], "--effect, --seed"),
    ],
    ids=["scenario", "set", "effect-seed"],
)
def test_from_recording_refuses_what_it_would_ignore(recorded, extra, named, capsys):
    _, path = recorded
    assert cli.main(["run", "--from-recording", str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert f"so {named} would be ignored" in err and len(err.strip().splitlines()) == 1
