"""`demo estimates`: every statement of its note asserted on its own runs (ARC and DIARC on the
paper's experiment, 20 s), recomputed here from the signals, the scenario's bounds and its plant."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.run.single import true_theta
from fosc_mj.theta import THETA_NAMES
from tests.demo_support import (
    assert_docs_quote,
    assert_note_printed_and_written,
    assert_one_unit_per_axis,
    rms,
    run,
    true_lines,
)

UNITS = {"b1": "N s/m", "b2": "N s/m", "Ff1": "N", "Ff2": "N", "Delta1n": "N", "Delta2n": "N"}
LABELS = {"arc": "ARC", "diarc": "DIARC"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("estimates", tmp_path_factory)


def _true(run) -> dict[str, float]:
    return dict(zip(THETA_NAMES, true_theta(run.scenario), strict=True))


def _end(run) -> dict[str, float]:
    return {n: float(run.result.signal(f"theta_hat_{n}")[-1]) for n in THETA_NAMES}


def _on_bound(run, window_s: float) -> dict[str, float]:
    r, b = run.result, run.scenario.theta_bounds
    last = r.t_s > r.t_s[-1] - window_s
    return {
        n: float(
            np.mean((r.signal(f"theta_hat_{n}")[last] <= b.lower[i]) | (r.signal(f"theta_hat_{n}")[last] >= b.upper[i]))
        )
        for i, n in enumerate(THETA_NAMES)
    }


def test_the_note_is_printed_and_written_beside_the_figure(demo):
    assert_note_printed_and_written(demo)
    assert list(demo.runs) == ["arc", "diarc"]
    assert all(r.scenario == demo.runs["arc"].scenario for r in demo.runs.values())


def test_l2e_and_e_f_of_both(demo):
    window = demo.runs["arc"].scenario.final_window_s
    parts = []
    for name, label in LABELS.items():
        r = demo.runs[name].result
        l2e = 1e3 * rms(r.tracking_error_m)
        e_f = 1e3 * np.max(np.abs(r.tracking_error_m[r.t_s > r.t_s[-1] - window]))
        assert r.t_s[-1] > 19.0 and demo.runs[name].metrics.outcome == "tracking"
        parts.append((f"{label} {l2e:.4f} mm", f"{label} {e_f:.4f} mm"))
    (a_l2, a_f), (d_l2, d_f) = parts
    assert f"- L2[e]: {a_l2}, {d_l2}; e_F (the largest |z1| over the last {window:g} s): {a_f}, {d_f}." in demo.note


def test_the_final_estimates_against_the_true_values(demo):
    window = demo.runs["arc"].scenario.final_window_s
    true = _true(demo.runs["arc"])
    for n in THETA_NAMES:
        cells = [f"{true[n]:.3f}"]
        for name in LABELS:
            end, share = _end(demo.runs[name])[n], _on_bound(demo.runs[name], window)[n]
            cells += [f"{abs(end):.3f}" if abs(end) < 5e-4 else f"{end:.3f}", f"{100 * share:.0f}"]
        assert f"| {n} [{UNITS[n]}] | " + " | ".join(cells) + " |" in demo.note


def test_the_farthest_estimate_of_each(demo):
    true = _true(demo.runs["arc"])
    nonzero = [n for n in THETA_NAMES if true[n] != 0]
    zero = [n for n in THETA_NAMES if true[n] == 0]
    assert nonzero and zero
    text = {}
    for name in LABELS:
        end = _end(demo.runs[name])
        pct = {n: 100 * abs(end[n] / true[n] - 1) for n in nonzero}
        worst = max(pct, key=pct.get)
        assert all(pct[worst] >= v for v in pct.values())
        off = {n: abs(end[n]) for n in zero}
        worst0 = max(off, key=off.get)
        text[name] = (
            f"{worst} ({pct[worst]:.0f} % off)",
            f"{worst0} ends {off[worst0]:.3f} N",
            f"{worst0} {off[worst0]:.3f} N",
        )
    assert f"DIARC's farthest from it at the end is {text['diarc'][0]}, ARC's {text['arc'][0]}." in demo.note
    assert f"DIARC's {text['diarc'][1]} from it, ARC's {text['arc'][2]}." in demo.note


def test_the_share_on_a_projection_bound(demo):
    window = demo.runs["arc"].scenario.final_window_s
    for name, label in LABELS.items():
        share = _on_bound(demo.runs[name], window)
        held = sorted((n for n in THETA_NAMES if share[n] > 0), key=lambda n: -share[n])
        listed = ", ".join(f"{n} {100 * share[n]:.0f} %" for n in held) or "none of them"
        assert f"{label} {listed}" in demo.note.split("on a projection bound:")[1].split("\n")[0]


def test_the_figure_draws_both_estimates_the_true_values_dashed_in_their_colour_and_the_bounds(demo):
    assert_one_unit_per_axis(demo)
    run = demo.runs["arc"]
    true, b = _true(run), run.scenario.theta_bounds
    assert true_lines(demo) == {f"true {n} = {true[n]:.3g} {UNITS[n]}": true[n] for n in THETA_NAMES}
    drawn = set()
    for panel in demo.panels[1:]:
        ylabel, lines = panel.ylabel, panel.lines
        styles = {line.label: line.style for line in lines if line.style}
        for label in (line.label for line in lines):
            name = label.split()[0] if not label.startswith("true ") else label.split()[1]
            if name not in THETA_NAMES:
                continue
            assert ylabel.endswith(f"[{UNITS[name]}]")
            estimates = [styles[f"{name} ({lab}) [{UNITS[name]}]"] for lab in LABELS.values()]
            true_style = styles[f"true {name} = {true[name]:.3g} {UNITS[name]}"]
            assert true_style["ls"] == "--" and all(s["color"] == true_style["color"] for s in estimates)
            drawn.add(name)
        bounds = {float(line.y[0]) for line in lines if line.label.startswith("bound of ")}
        names = [n for n in THETA_NAMES if f"{n} (ARC) [{UNITS[n]}]" in styles]
        expected = {float(v) for n in names for v in (b.lower[THETA_NAMES.index(n)], b.upper[THETA_NAMES.index(n)])}
        assert bounds == expected
    assert drawn == set(THETA_NAMES)
    for name in LABELS:  # the drawn estimates are the recorded ones
        r = demo.runs[name].result
        for panel in demo.panels[1:]:
            for line in panel.lines:
                n = line.label.split()[0]
                if n in THETA_NAMES and line.label == f"{n} ({LABELS[name]}) [{UNITS[n]}]":
                    np.testing.assert_array_equal(line.y, r.signal(f"theta_hat_{n}"))


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "estimates")
