"""Every figure the project draws carries units a student can read: each axis label has a unit in
brackets (or says dimensionless), every legend entry that names a quantity has one, legends stand
outside the axes, and values spanning decades are on a log scale. Figures are caught as they are
saved (`figures.save`), from the same code paths the commands use."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.experiments import stress
from fosc_mj.run import compare
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS
from fosc_mj.viz import figures

UNIT = re.compile(r"\[[^\]]+\]|dimensionless")
VALUE_WITH_UNIT = re.compile(r"= -?\d[\d.eE+-]* [A-Za-z][\w /^.-]*$")  # a legend's "true Ff1 = 1.03 N"


@pytest.fixture
def drawn(monkeypatch):
    """The figures saved while the test runs, in order."""
    caught = []
    save = figures.save

    def keep(fig, path):
        caught.append(fig)
        return save(fig, path)

    monkeypatch.setattr(figures, "save", keep)
    return caught


def assert_readable(fig, run_names=(), *, legend_units: bool = True) -> None:
    """Every axis labelled with a unit, legends outside the axes; legend entries with a unit unless
    they name a run (`legend_units`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    assert fig.axes
    renderer = FigureCanvasAgg(fig).get_renderer()  # the figure was saved and closed: lay it out again
    fig.draw(renderer)
    for ax in fig.axes:
        for label in (ax.get_ylabel(), ax.get_xlabel()):
            if label:
                assert UNIT.search(label), f"axis label {label!r} ({ax.get_title()!r}) has no unit"
        assert ax.get_ylabel(), f"panel {ax.get_title()!r} has no y label"
        legend = ax.get_legend()
        if legend is None:
            continue
        box, axes_box = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
        assert box.x0 >= axes_box.x1 - 1, f"the legend of {ax.get_title()!r} covers the data"
        for text in legend.get_texts() if legend_units else ():
            entry = text.get_text()
            if entry not in run_names and not entry.startswith("diverged"):
                has_unit = UNIT.search(entry) or VALUE_WITH_UNIT.search(entry)
                assert has_unit, f"legend entry {entry!r} ({ax.get_title()!r}) has no unit"


def test_run_plot_draws_estimates_and_true_values_one_unit_per_axis(tmp_path, drawn):
    assert cli.main(["run", "--duration-s", "1", "--plot", str(tmp_path / "run.png"), "--quiet"]) == 0
    (fig,) = drawn
    assert_readable(fig)
    titles = [ax.get_ylabel() for ax in fig.axes]
    assert "theta_hat [N s/m]" in titles and "theta_hat [N]" in titles
    damping = fig.axes[titles.index("theta_hat [N s/m]")]
    labels = [line.get_label() for line in damping.get_lines()]
    assert "b2 true [N s/m]" in labels
    true_b2 = damping.get_lines()[labels.index("b2 true [N s/m]")].get_ydata()
    assert np.all(np.asarray(true_b2) == SCENARIOS["paper"].plant.damping_cart2_n_s_per_m)


def test_compare_plot_in_si_and_in_the_normalised_units_of_wie_bernstein(tmp_path, drawn):
    assert (
        cli.main(
            ["compare", "--duration-s", "0.5", "--controllers", "arc,pid", "--plot", str(tmp_path / "c.png"), "--quiet"]
        )
        == 0
    )
    assert (
        cli.main(
            [
                "compare",
                "wie_bernstein",
                "--duration-s",
                "1",
                "--controllers",
                "lqr",
                "--plot",
                str(tmp_path / "w.png"),
                "--quiet",
            ]
        )
        == 0
    )
    si, normalised = drawn
    assert_readable(si, ("arc", "pid"))
    assert_readable(normalised, ("lqr",))
    assert si.axes[0].get_ylabel().endswith("[mm]") and si.axes[1].get_ylabel() == "u [V]"
    # m1 = m2 = k = 1, |u| <= 1: neither millimetres nor volts
    assert all("dimensionless" in ax.get_ylabel() for ax in normalised.axes)


def test_plot_command_draws_a_run_a_comparison_and_every_demo_recording(tmp_path, drawn):
    scenario = SCENARIOS["paper"].replace(duration_s=0.5)
    run_scenario(scenario).save_recording(tmp_path / "run.rrd")
    runs = compare.compare(scenario, ("arc", "drc", "lqr"))
    compare.save_recording(runs, tmp_path / "cmp.rrd")
    for name in ("run", "cmp"):
        assert cli.main(["plot", str(tmp_path / f"{name}.rrd"), "--out", str(tmp_path / f"{name}.png")]) == 0
    run_fig, cmp_fig = drawn
    assert_readable(run_fig)
    assert_readable(cmp_fig, ("arc", "drc", "lqr"))
    errors = cmp_fig.axes[0]
    assert [line.get_label() for line in errors.get_lines()] == ["arc", "drc", "lqr"]
    # the recorded error is what the runs computed, in mm
    np.testing.assert_allclose(errors.get_lines()[1].get_ydata(), 1e3 * runs["drc"].result.tracking_error_m)
    e_f = next(ax for ax in cmp_fig.axes if ax.get_ylabel().startswith("e_F"))
    expected = [1e3 * runs[n].metrics.e_final_max_m for n in ("arc", "drc", "lqr")]
    np.testing.assert_allclose(e_f.get_lines()[0].get_ydata(), expected)


@pytest.mark.parametrize(
    "name", ["why_adapt", "estimates", "backstepping", "friction", "unmatched", "robustness", "sensing"]
)
def test_plot_of_a_demo_recording_draws_the_demos_own_figure(tmp_path, drawn, name):
    from fosc_mj.teaching.demos import run_demo

    output = run_demo(name, out_dir=tmp_path, duration_s=0.4)
    assert cli.main(["plot", str(output.recording), "--out", str(tmp_path / "again.png")]) == 0
    demo_fig, plotted = drawn
    assert [ax.get_title() for ax in plotted.axes] == [ax.get_title() for ax in demo_fig.axes]
    for mine, theirs in zip(plotted.axes, demo_fig.axes, strict=True):  # the same runs, at the recorded duration
        for a, b in zip(mine.get_lines(), theirs.get_lines(), strict=True):
            assert a.get_label() == b.get_label()
            np.testing.assert_array_equal(a.get_ydata(), b.get_ydata())


def test_plot_of_a_demo_recording_from_an_unknown_demo_is_one_line(tmp_path, capsys):
    from fosc_mj.run import compare
    from fosc_mj.scenario import SCENARIOS

    runs = compare.compare(SCENARIOS["paper"].replace(duration_s=0.2), ("arc",))
    path = compare.save_recording(runs, tmp_path / "d.rrd", explanation="# x", properties={"demo": {"name": "nosuch"}})
    assert cli.main(["plot", str(path), "--out", str(tmp_path / "d.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fosc-mj: error: the recording is of demo 'nosuch', which this fosc-mj lacks")
    assert "\n" not in err


def test_demo_figures_carry_units(tmp_path, drawn):
    """The demos' own panels (their labels are fosc_mj.teaching.demos's): units on every axis, legends
    outside, every legend entry that is a quantity with its unit ("b1 (ARC) [N s/m]"); an entry
    that names one of the demo's runs needs none."""
    from fosc_mj.teaching.demos import DEMOS, run_demo

    for name in DEMOS:
        drawn.clear()
        output = run_demo(name, out_dir=tmp_path, duration_s=0.3)
        assert_readable(drawn[0], tuple(output.runs))


def test_values_spanning_decades_get_a_log_axis_and_few_points_markers(tmp_path, drawn):
    factors = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    e_f = np.array([0.12, 0.24, 0.9, 4.0, 12.0])  # mm: 0.12 and 0.24 must stay apart
    Panel, Line = figures.Panel, figures.Line
    spread_line, narrow_line = Line("e_F [mm]", factors, e_f), Line("e_F [mm]", factors, 1 + e_f / 100)
    figures.plot_panels(tmp_path / "p.png", [Panel("e_F", "e_F [mm]", [spread_line], "friction factor [-]")])
    figures.plot_panels(tmp_path / "q.png", [Panel("e_F", "e_F [mm]", [narrow_line], "x [-]")])
    spread, narrow = drawn
    assert spread.axes[0].get_yscale() == "log" and narrow.axes[0].get_yscale() == "linear"
    assert spread.axes[0].get_lines()[0].get_marker() == "o"


def test_stress_figures_carry_units(tmp_path, drawn):
    axis = stress.parse_axis("mismatch.coulomb_cart1_n=1,2")
    rows = stress.sweep(
        SCENARIOS["paper"].replace(duration_s=0.3), [axis], ("arc", "lqr"), samples=2, seed=0, workers=1
    )
    stress.summary_figures(rows, [axis], tmp_path)
    (fig,) = drawn
    assert_readable(fig, ("arc", "lqr"))
