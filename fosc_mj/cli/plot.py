"""`fosc-mj plot`: the paper's figures from a recording."""

from __future__ import annotations

import argparse
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.cli.common import (
    EXIT_OK,
    FIGURE_SUFFIXES,
    report_written,
)
from fosc_mj.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    plot = sub.add_parser(
        "plot",
        help="draw the paper's figures from a recording",
        description="Draw Fig. 2 (reference, y1, tracking error), Fig. 3 (voltage) and theta_hat from a recording.",
        epilog="example:\n  fosc-mj plot runs/arc.rrd --out runs/arc.png",
        formatter_class=raw,
    )
    plot.add_argument("recording", metavar="RUN.rrd")
    plot.add_argument("--out", metavar="PATH.png", help="output image (default: RUN.png beside the recording)")


def execute(args: argparse.Namespace) -> int:
    import numpy as np

    from fosc_mj.viz import figures, readback

    recording = Path(args.recording)
    default = recording.with_suffix(".png").name
    out = args.out if args.out else str(recording.with_suffix(".png"))
    out = outputs.resolve(out, flag="--out", label="figure", default_name=default, suffixes=FIGURE_SUFFIXES)
    entities = ["/tracking/position", "/control/voltage", "/adaptation/theta_hat"]
    rec = readback.read(args.recording, entities)
    missing = [e for e in entities[:2] if e not in rec.series or not rec.series[e][0].size]
    if missing:
        raise ConfigError(
            f"recording {args.recording!r} holds no {' nor '.join(missing)}; allowed: a fosc-mj run recording"
        )
    # the times every series holds (a recording cut short may end one series before another)
    common = rec.series["/tracking/position"][0]
    for entity in entities:
        if entity in rec.series:
            common = np.intersect1d(common, rec.series[entity][0])

    def at(entity):
        t, values = rec.series[entity]
        return values[np.isin(t, common)]

    position, voltage = at("/tracking/position"), at("/control/voltage")
    theta = at("/adaptation/theta_hat") if "/adaptation/theta_hat" in rec.series else None
    title = f"{rec.properties.get('scenario:name', '')} / {rec.properties.get('scenario:controller', '')}"
    figures.plot(out, common, position[:, 0], position[:, 1], voltage[:, 0], theta, title=title)
    report_written((("figure", out),))
    return EXIT_OK
