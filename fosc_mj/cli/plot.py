"""`fosc-mj plot`: the figure of any fosc-mj recording (a run, a comparison, a demo)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.cli.common import (
    EXIT_OK,
    FIGURE_SUFFIXES,
    GLOSSARY,
    report_written,
)


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    plot = sub.add_parser(
        "plot",
        help="draw the figure of a recording (run, compare or demo)",
        description=(
            "Draw a recording's figure: for a run, Fig. 2 (reference, y1, tracking error), Fig. 3 (voltage) and "
            "theta_hat beside its true values; for a comparison, every run's z1 and u, their e_F and the "
            "estimates of the first run that adapts them; for a demo's recording, the demo's own figure (the "
            "demo run again at its recorded duration: the same runs, bit for bit on this machine)."
        ),
        epilog="example:\n  fosc-mj plot runs/arc.rrd --out runs/arc.png\n\n" + GLOSSARY,
        formatter_class=raw,
    )
    plot.add_argument("recording", metavar="RUN.rrd")
    plot.add_argument("--out", metavar="PATH.png", help="output image (default: RUN.png beside the recording)")


# a demo's recording holds its runs up to the last control period: its duration, within a period
REPLAY_SLACK, REPLAY_SLACK_S = 0.01, 0.1


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.viz import figures, readback

    recording = Path(args.recording)
    default = recording.with_suffix(".png").name
    out = args.out if args.out else str(recording.with_suffix(".png"))
    out = outputs.resolve(out, flag="--out", label="figure", default_name=default, suffixes=FIGURE_SUFFIXES)
    rec = readback.read(args.recording, suffixes=figures.PLOTTED)
    demo = rec.properties.get("demo:name")
    if isinstance(demo, str):
        _demo_figure(demo, rec.properties.get("demo:duration_s"), _held_s(rec), out)
        report_written((("figure", out),))
        return EXIT_OK
    runs = rec.runs()
    if runs == [""]:
        title = f"{rec.properties.get('scenario:name', '')} / {rec.properties.get('scenario:controller', '')}"
    else:
        scenario = rec.run_properties(runs[0], "scenario").get("name", "") if runs else ""
        title = f"{scenario}: {', '.join(r.strip('/') for r in runs)}"
    fig = figures.recording_figure(rec, title=title)
    figures.save(fig, out)
    report_written((("figure", out),))
    return EXIT_OK


def _held_s(rec) -> float:
    """The simulated time the recording's series reach (s), 0 where it holds none."""
    return max((float(t[-1]) for t, _ in rec.series.values() if len(t)), default=0.0)


def _demo_figure(name: str, duration_s: object, held_s: float, out) -> None:
    """The figure `fosc-mj demo NAME` draws, from the demo run again at the recorded duration: no
    longer than the runs the recording holds (a file that only claims a long demo is refused,
    rather than bought with minutes of runs and gigabytes)."""
    from fosc_mj.errors import ConfigError, is_finite_number
    from fosc_mj.teaching.demos import DEMOS
    from fosc_mj.viz import figures

    if name not in DEMOS:
        raise ConfigError(f"the recording is of demo {name!r}, which this fosc-mj lacks; allowed: {', '.join(DEMOS)}")
    if duration_s is not None and not (is_finite_number(duration_s) and duration_s > 0):
        raise ConfigError(f"the recording's demo duration {duration_s!r} is invalid; allowed: a number of seconds > 0")
    if duration_s is not None and duration_s > held_s * (1 + REPLAY_SLACK) + REPLAY_SLACK_S:
        raise ConfigError(
            f"the recording claims a demo of {duration_s:g} s but holds {held_s:g} s of its runs; "
            "allowed: a recording fosc-mj demo wrote (its runs span the demo's duration)"
        )
    built = DEMOS[name].build(duration_s, None)
    figures.plot_panels(out, built.panels, title=f"demo: {name}")
