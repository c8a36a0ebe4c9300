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
            "theta_hat beside its true values; for a comparison or a demo, every run's z1 and u, their e_F, the "
            "estimates of the first run that adapts them, and for a demo the first run's backstepping signals."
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
