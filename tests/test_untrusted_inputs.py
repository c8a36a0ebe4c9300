"""Inputs fosc-mj does not trust: names that would leave the output folder, files and recordings
someone else wrote, sizes that would stall a sweep, tables planted for --resume. Each is refused
before any work with one line and exit 2; nothing is written outside the folder asked for."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from fosc_mj import cli
from fosc_mj.catalog.controllers import ControllerSpec
from fosc_mj.cli import common
from fosc_mj.errors import ConfigError
from fosc_mj.experiments import stress
from fosc_mj.names import NAME_MAX_CHARS, default_file_name, is_safe_name
from fosc_mj.run import compare
from fosc_mj.scenario import SCENARIOS, Scenario, apply_settings, from_dict, from_recorded, load_toml
from fosc_mj.scenario.assignments import parse_assignment
from fosc_mj.sim.metrics import SCALAR_METRIC_KEYS as METRIC_KEYS  # what a sweep table holds

TRAVERSAL = "../../escaped/pwn"
BAD_NAMES = [TRAVERSAL, "..", "a/b", "/abs", ".hidden", "-flag", "", "x" * (NAME_MAX_CHARS + 1), "a..b", "a b"]


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working folder two levels down, so that a name escaping it lands in tmp_path."""
    folder = tmp_path / "a" / "b"
    folder.mkdir(parents=True)
    monkeypatch.chdir(folder)
    return folder


def nothing_escaped(tmp_path: Path) -> bool:
    return not list(tmp_path.rglob("*pwn*")) and not (tmp_path / "escaped").exists()


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fosc-mj: error: "), err
    return err[0]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_scenario_name_that_is_no_plain_file_name_is_refused(name):
    assert not is_safe_name(name)
    with pytest.raises(ConfigError, match="scenario name .* is invalid; allowed: 1 to 64 letters"):
        Scenario(name=name)


def test_every_built_in_scenario_and_controller_has_a_safe_name():
    from fosc_mj.catalog.controllers import CONTROLLERS

    assert all(is_safe_name(n) and SCENARIOS[n].name == n for n in SCENARIOS)
    assert all(is_safe_name(n) for n in CONTROLLERS)
    assert is_safe_name("p2p_fast-v1.2")


@pytest.mark.parametrize(
    "command",
    [
        ["run", "evil.toml", "--metrics", "--save", "--plot"],
        ["compare", "evil.toml", "--table", "--save", "--plot", "--controllers", "arc"],
        ["stress", "evil.toml", "--samples", "1", "--controllers", "arc"],
        ["run", "--set", f"name={TRAVERSAL}", "--metrics", "--save", "--plot"],
        ["run", "--set", f'name="{TRAVERSAL}"', "--metrics"],
        ["compare", "--set", f"name={TRAVERSAL}", "--table"],
        ["run", "--set", "name=", "--metrics"],
    ],
)
def test_a_traversal_name_from_a_file_or_the_command_line_writes_nothing(command, work, tmp_path, capsys):
    (work / "evil.toml").write_text(f'name = "{TRAVERSAL}"\nduration_s = 0.1\n')
    assert cli.main(command) == 2
    assert "scenario name" in one_line_error(capsys)
    assert nothing_escaped(tmp_path) and not (work / "runs").exists()


def test_a_traversal_name_in_a_recording_writes_nothing(work, tmp_path, capsys, monkeypatch):
    import json

    from fosc_mj.scenario import to_dict
    from fosc_mj.viz import readback

    document = {"controller": "arc", "scenario": {**to_dict(SCENARIOS["paper"]), "name": TRAVERSAL}}

    class Planted:
        properties = {"scenario:json": json.dumps(document)}

    monkeypatch.setattr(readback, "read", lambda path, entities=None: Planted())
    assert cli.main(["run", "--from-recording", "colleague.rrd", "--metrics", "--save", "--plot"]) == 2
    assert "recording 'colleague.rrd': scenario name '../../escaped/pwn' is invalid" in one_line_error(capsys)
    assert nothing_escaped(tmp_path) and not (work / "runs").exists()


def test_a_toml_file_whose_stem_is_no_name_is_refused_unless_it_names_itself(tmp_path):
    odd = tmp_path / "my scenario.toml"
    odd.write_text("duration_s = 1.0\n")
    with pytest.raises(ConfigError, match="its stem 'my scenario' is not a valid scenario name"):
        load_toml(str(odd))
    odd.write_text('name = "mine"\nduration_s = 1.0\n')
    assert load_toml(str(odd)).name == "mine"


def test_a_controller_registration_with_a_path_or_a_long_name_is_refused():
    def spec(name):
        return ControllerSpec(name, "a toy", "pid", SCENARIOS["paper"].pid.__class__, lambda s: None)

    for name in ("../pwn", "a/b", "x" * (NAME_MAX_CHARS + 1), "Arc"):
        with pytest.raises(ConfigError, match="controller.name"):
            spec(name)
    assert spec("toy_2").name == "toy_2"


def test_default_output_files_stay_inside_their_folder(work):
    for value, folder in ((common.AUTO, work / "runs"), ("elsewhere/", work / "elsewhere")):
        path = Path(common.output_path(value, "--metrics", "metrics", "paper_arc", (".json",)))
        assert path.name == "paper_arc.json" and path.resolve().parent == folder.resolve()
    for stem in ("../../escaped/pwn", "..", "a/b", ".hidden", ""):
        with pytest.raises(ConfigError, match="output file name .* is invalid"):
            default_file_name(stem, ".json")
    with pytest.raises(ConfigError, match="output file name"):
        common.output_path(common.AUTO, "--metrics", "metrics", "../x", (".json",))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not json", "no JSON object"),
        ("[1, 2]", "no JSON object"),
        ("[" * 100_000 + "]" * 100_000, "no JSON object"),
        ("1" + "0" * 5000, "no JSON object"),
        ('{"scenario": 5, "controller": "arc"}', "no scenario table and controller name"),
        ('{"scenario": {}}', "no scenario table and controller name"),
        ('{"scenario": {"reference": 5}, "controller": "arc"}', "reference = 5 is invalid"),
        ('{"scenario": {"reference": {"type": []}}, "controller": "arc"}', "unknown reference type"),
        ('{"scenario": {"initial_state": 5}, "controller": "arc"}', "wrong type"),
        ('{"scenario": {"controller": []}, "controller": "arc"}', "controller = () is invalid"),
        ('{"scenario": {"plant": [1]}, "controller": "arc"}', "plant = [1] is invalid"),
        ('{"scenario": {}, "controller": "pwn"}', "unknown controller 'pwn'"),
        ('{"scenario": {"duration_s": "x"}, "controller": "arc"}', "duration_s = 'x' is invalid"),
    ],
)
def test_a_malformed_recorded_scenario_is_one_line(text, message):
    with pytest.raises(ConfigError, match=re.escape(message)) as caught:
        from_recorded(text, "colleague.rrd")
    assert "\n" not in str(caught.value) and str(caught.value).startswith("recording 'colleague.rrd'")


def test_a_malformed_recorded_scenario_exits_2_through_the_command_line(work, capsys, monkeypatch):
    from fosc_mj.viz import readback

    class Planted:
        properties = {"scenario:json": "{not json"}

    monkeypatch.setattr(readback, "read", lambda path, entities=None: Planted())
    assert cli.main(["run", "--from-recording", "colleague.rrd", "--metrics"]) == 2
    assert "no JSON object" in one_line_error(capsys)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("duration_s = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
        ("seed = 1" + "0" * 5000 + "\n", "nested too deeply or holds a number too long"),
        ("seed" + ".a" * 3000 + " = 1\n", "nested too deeply"),
        (b"name = '\xff\xfe'\n", "is not UTF-8"),
        ("# " + "x" * (1 << 20) + "\n", "is larger than 1048576 bytes"),
    ],
)
def test_a_scenario_file_too_deep_too_large_or_not_text_exits_2_with_one_line(content, message, work, capsys):
    path = work / "planted.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert cli.main(["run", str(path), "--quiet"]) == 2
    assert message in one_line_error(capsys)


@pytest.mark.parametrize(
    "setting",
    ["arc.k1=" + "[" * 5000 + "]" * 5000, "seed=1" + "0" * 5000, "reference=" + "{a=" * 2000 + "1" + "}" * 2000],
)
def test_a_set_value_too_deep_or_too_long_exits_2_with_one_line(setting, work, capsys):
    assert cli.main(["show", "--set", setting]) == 2
    assert "--set" in one_line_error(capsys)


def test_sweeps_beyond_the_run_cap_are_refused_before_any_point_is_drawn(work, capsys):
    values = ",".join(f"{0.1 + i * 0.01:.2f}" for i in range(400))
    grid = [
        stress.parse_axis(f"mismatch.mass_cart1_kg={values}"),
        stress.parse_axis(f"mismatch.mass_cart2_kg={values}"),
    ]
    with pytest.raises(
        ConfigError, match=r"400 x 400 grid points x 1 controller\(s\) is 160000 runs; allowed: at most"
    ):
        stress.plan(grid, 1, 0)
    assert len(stress.plan(grid[:1], 1, 0)) == 400
    assert cli.main(["stress", "--samples", "200000", "--out", "x"]) == 2
    assert f"allowed: at most {stress.MAX_RUNS} runs" in one_line_error(capsys)
    assert cli.main(["stress", "--samples", "40000", "--controllers", "arc,drc,lqr", "--out", "x"]) == 2
    assert "is 120000 runs" in one_line_error(capsys)
    assert not (work / "x" / "stress_results.csv").exists()
    with pytest.raises(ConfigError, match=r"--workers 5000 is invalid; allowed: an integer in \[1, 1024\]"):
        stress.run_jobs([], workers=5000)
    with pytest.raises(ConfigError, match="names arc twice"):
        compare.parse_controllers("arc,lqr,arc")


def test_a_multisine_with_more_components_than_the_cap_is_refused():
    n = 65
    reference = {"type": "multisine", "amplitudes_m": [1e-3] * n, "frequencies_hz": [1.0] * n, "phases_rad": [0.0] * n}
    with pytest.raises(ConfigError, match="same non-zero length, at most 64"):
        from_dict({"reference": reference})
    reference = {k: v[:64] if isinstance(v, list) else v for k, v in reference.items()}
    assert len(from_dict({"reference": reference}).reference.parts) == 64


# --- resumed tables -------------------------------------------------------------------------------

AXIS = "delay.periods=1,2,3"


def fake_rows(points, controllers=("arc",)):
    def metrics(i):
        values = {k: 1e-3 * (i + 1) for k in METRIC_KEYS}
        values.update(diverged=i == 1, theta_hat_in_bounds=True, steps=100 + i, c_u=math.nan)
        values.update(outcome="diverged" if i == 1 else "tracking")
        return values

    rows = [stress.Row(i, c, dict(p), "", metrics(i)) for i, p in enumerate(points) for c in controllers]
    failed = stress.Row(len(points) - 1, "lqr", dict(points[-1]), "RuntimeError: boom", dict(stress.FAILED_METRICS))
    return [*rows, failed]


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_a_table_written_and_read_back_holds_the_same_typed_rows(suffix, tmp_path):
    axes = [stress.parse_axis(AXIS)]
    points = stress.plan(axes, 1, 0)
    rows = fake_rows(points)
    path = stress.write_table(rows, tmp_path / f"stress_results.{suffix}", axes)
    back = stress.read_rows(path, points, ("arc", "lqr"))
    assert [r.run for r in back] == [r.run for r in sorted(rows, key=lambda r: (r.run, r.controller))]
    by_key = {(r.run, r.controller): r for r in back}
    for r in rows:
        got = by_key[(r.run, r.controller)]
        assert got.point == r.point and got.error == r.error and got.diverged is r.diverged
        assert set(got.metrics) == set(r.metrics) and all(
            (got.metrics[k] == v or (v != v and got.metrics[k] != got.metrics[k])) and type(got.metrics[k]) is type(v)
            for k, v in r.metrics.items()
        )
    again = stress.write_table(back, tmp_path / f"again.{suffix}", axes)
    if suffix == "csv":
        assert again.read_text() == path.read_text()  # the CSV format holds


def planted(tmp_path, edit) -> Path:
    """A CSV table of this sweep with one edit applied to its text."""
    axes = [stress.parse_axis(AXIS)]
    path = stress.write_table(fake_rows(stress.plan(axes, 1, 0))[:-1], tmp_path / "stress_results.csv", axes)
    path.write_text(edit(path.read_text()))
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda t: t.replace("{'delay.periods': 2.0}", "{'delay.periods': 100000.0}"),
            "is not at this sweep's point 1",
        ),
        (lambda t: t.replace("\n1,arc,", "\n7,arc,"), "run '7' is not one of this sweep's 3 points"),
        (lambda t: t.replace("\n1,arc,", "\n-1,arc,"), "run '-1' is not one of"),
        (lambda t: t.replace("\n1,arc,", "\n1,pwn,"), "controller 'pwn' is not one of arc"),
        (lambda t: t.replace(",True,", ",maybe,", 1), "= 'maybe' is invalid; allowed: True or False"),
        (lambda t: t.replace(",101,", ",many,"), "steps = 'many' is invalid; allowed: a number"),
        (lambda t: t.replace(t.splitlines()[2], t.splitlines()[1]), "repeats run 0 of arc"),
        (lambda t: t.replace("axis_values", "values"), "has no column 'axis_values'"),
        (lambda t: "\0" * 10 + t, "has no column 'run'"),
        (lambda t: t + '"' + "x" * 200_000 + '"\n', "cannot read"),  # a field beyond csv's limit
        (lambda t: t + "\n".join(t.splitlines()[1:]) * 3 + "\n", "has more than 3 rows"),
    ],
)
def test_a_resumed_row_that_is_not_a_run_of_this_sweep_is_refused(edit, message, tmp_path):
    axes = [stress.parse_axis(AXIS)]
    path = planted(tmp_path, edit)
    with pytest.raises(ConfigError, match=re.escape(message)) as caught:
        stress.read_rows(path, stress.plan(axes, 1, 0), ("arc",))
    assert "\n" not in str(caught.value)


def test_a_planted_table_stops_resume_before_any_run(work, capsys):
    out = work / "out"
    out.mkdir()
    path = planted(out, lambda t: t.replace("{'delay.periods': 2.0}", "{'delay.periods': 1e9}"))
    before = path.read_text()
    args = ["stress", "--effect", AXIS, "--controllers", "arc", "--duration-s", "0.1", "--out", "out", "--resume"]
    assert cli.main(args) == 2
    assert "is not at this sweep's point 1" in one_line_error(capsys)
    assert path.read_text() == before and not (out / "worst_arc.rrd").exists()


def test_a_resumed_table_larger_than_the_cap_is_refused_unread(tmp_path, monkeypatch):
    axes = [stress.parse_axis(AXIS)]
    path = planted(tmp_path, lambda t: t)
    monkeypatch.setattr(stress.table, "MAX_TABLE_BYTES", 100)
    with pytest.raises(ConfigError, match="allowed: a results table of at most 100 B"):
        stress.read_rows(path, stress.plan(axes, 1, 0), ("arc",))


# --- KEY=VALUE -----------------------------------------------------------------------------------


def test_one_parser_reads_key_value_items_as_toml_literals_or_bare_words():
    def value(item):
        return parse_assignment(item, error="bad").value

    assert value("arc.k1=25") == 25 and value("x=1e-3") == 1e-3 and value("x=true") is True
    assert value("x=[1, 2]") == [1, 2] and value('x="a b"') == "a b" and value("engine.integrator=rk4") == "rk4"
    item = parse_assignment(" motor_lag.time_constant_s =0.001:0.05", error="bad", toml=False)
    assert (item.key, item.text, item.value) == ("motor_lag.time_constant_s", "0.001:0.05", "0.001:0.05")
    assert parse_assignment("a=b=c", error="bad").text == "b=c"
    for item in ("nonsense", "=5", " =5"):
        with pytest.raises(ConfigError, match="^bad$"):
            parse_assignment(item, error="bad")
    with pytest.raises(ConfigError, match="nested too deeply or has too many digits"):
        parse_assignment("x=" + "[" * 5000, error="bad")


def test_set_effect_and_axis_items_read_values_alike():
    scenario = apply_settings(SCENARIOS["paper"], ["arc.k1=2.5e1", "engine.integrator=rk4", "duration_s=1"])
    assert scenario.arc.k1 == 25.0 and scenario.engine.integrator == "rk4" and scenario.duration_s == 1
    effects = common.parse_effects(["motor_lag:time_constant_s=1e-2", "hard_stiction", "delay:periods=2,"])
    assert effects == {"motor_lag": {"time_constant_s": 0.01}, "hard_stiction": {}, "delay": {"periods": 2}}
    with pytest.raises(ConfigError, match=r"--effect 'motor_lag:oops' is invalid; allowed: NAME or NAME:key=value"):
        common.parse_effects(["motor_lag:oops"])
    with pytest.raises(ConfigError, match=r"--set 'nonsense' is invalid; allowed: section.key=value"):
        apply_settings(SCENARIOS["paper"], ["nonsense"])
    assert stress.parse_axis("motor_lag.time_constant_s=1e-3:0.01").low == 1e-3
    with pytest.raises(ConfigError, match="allowed: SECTION.KEY=LOW:HIGH"):
        stress.parse_axis("=1:2")
