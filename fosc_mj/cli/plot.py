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


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.viz import figures, readback

    recording = Path(args.recording)
    default = recording.with_suffix(".png").name
    out = args.out if args.out else str(recording.with_suffix(".png"))
    out = outputs.resolve(out, flag="--out", label="figure", default_name=default, suffixes=FIGURE_SUFFIXES)
    rec = readback.read(args.recording, suffixes=figures.PLOTTED)
    demo = rec.properties.get("demo:name")
    if isinstance(demo, str):
        _demo_figure(demo, rec.properties.get("demo:duration_s"), out)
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


def _demo_figure(name: str, duration_s: object, out) -> None:
    """The figure `fosc-mj demo NAME` draws, from the demo run again at the recorded duration."""
    from fosc_mj.errors import ConfigError, is_finite_number
    from fosc_mj.teaching.demos import DEMOS
    from fosc_mj.viz import figures

    if name not in DEMOS:
        raise ConfigError(f"the recording is of demo {name!r}, which this fosc-mj lacks; allowed: {', '.join(DEMOS)}")
    if duration_s is not None and not (is_finite_number(duration_s) and duration_s > 0):
        raise ConfigError(f"the recording's demo duration {duration_s!r} is invalid; allowed: a number of seconds > 0")
    built = DEMOS[name].build(duration_s, None)
    figures.plot_panels(out, built.panels, title=f"demo: {name}")
