"""`fosc-mj demo`: the teaching demos, optionally beside MuJoCo's passive viewer."""

from __future__ import annotations

import argparse
import sys
import threading

from fosc_mj import outputs
from fosc_mj.cli.common import (
    EXIT_OK,
    GLOSSARY,
    VIDEO_SUFFIXES,
    format_metrics,
    installed_command,
    render_video,
    report_written,
)
from fosc_mj.errors import ConfigError, FoscError


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    demo = sub.add_parser(
        "demo",
        help="teaching demos that write a recording and a figure",
        description="Run a teaching demo headless; it writes runs/demo_NAME.rrd (with notes) and runs/demo_NAME.png.",
        epilog=(
            "examples:\n  fosc-mj demo --list\n  fosc-mj demo why_adapt\n  fosc-mj demo friction --viewer\n"
            "  fosc-mj demo backstepping --duration-s 4 --video runs/backstepping.mp4\n\n" + GLOSSARY
        ),
        formatter_class=raw,
    )
    demo.add_argument("name", nargs="?", help="the demo to run (see --list)")
    demo.add_argument("--list", action="store_true", help="list the demos")
    demo.add_argument("--out", default="runs", metavar="DIR", help="output folder (default: runs)")
    demo.add_argument("--duration-s", type=float, help="simulated seconds per run (default: the demo's)")
    demo.add_argument("--viewer", action="store_true", help="also show MuJoCo's passive viewer (needs a display)")
    demo.add_argument(
        "--video",
        metavar="PATH.mp4",
        help="also render the demo's first run offscreen at 50 Hz with z1 overlaid, as MP4",
    )
    demo.add_argument("--quiet", action="store_true", help="print nothing but errors")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.teaching.demos import DEMOS, run_demo
    from fosc_mj.teaching.viewer import PassiveViewer

    if args.list or not args.name:
        width = max(len(n) for n in DEMOS)
        for name, demo in DEMOS.items():
            print(f"{name:{width}s}  {demo.summary}")
        return EXIT_OK
    if args.name not in DEMOS:
        from fosc_mj.errors import unknown_name

        raise unknown_name("demo", args.name, DEMOS)
    out = outputs.folder(args.out, flag="--out")
    video = None
    if args.video:
        video = str(
            outputs.resolve(
                args.video, flag="--video", label="video", default_name=f"demo_{args.name}.mp4", suffixes=VIDEO_SUFFIXES
            )
        )
    threads = set(threading.enumerate())
    viewer = _passive_viewer(PassiveViewer) if args.viewer else None
    try:
        output = run_demo(args.name, out_dir=out, duration_s=args.duration_s, progress=viewer)
    finally:
        if viewer is not None:  # closed here: a window still open at interpreter exit crashes GLFW
            _close_viewer(viewer, set(threading.enumerate()) - threads)
    if video:
        label, first = next(iter(output.runs.items()))
        render_video(video, first.scenario, first.result, label=f"demo {args.name}: {label}", quiet=args.quiet)
    if not args.quiet:
        print(f"demo {args.name}: {DEMOS[args.name].summary}")
        for label, run in output.runs.items():  # the glossary's names (demos.summary_lines says RMS z1)
            print("  " + format_metrics(args.name, label, run.metrics, has_estimates=_estimates(run)))
        print()
        print(output.note.rstrip("\n"))
        print()
        if outputs.written(output.recording):
            viewer = installed_command("rerun")
            print(f"recording written to {output.recording} (open it with: {viewer} {output.recording})")
        report_written((("figure", output.figure), ("note", output.note_file), ("video", video)))
    return EXIT_OK


def _estimates(run) -> bool:
    return any(n.startswith("theta_hat_") for n in run.result.signal_names)


def _passive_viewer(factory):
    """MuJoCo's passive viewer, or one line saying why it cannot open."""
    try:
        return factory()
    except FoscError:
        raise
    except Exception as exc:  # GLFW without a usable display or OpenGL
        reason = " ".join(str(exc).split()) or type(exc).__name__
        message = f"--viewer could not open MuJoCo's viewer ({reason}); allowed: a display with OpenGL"
        raise ConfigError(message) from None


def _close_viewer(viewer, threads: set) -> None:
    """Close MuJoCo's passive viewer and wait for its render thread to destroy its window: GLFW's
    atexit teardown while that thread still runs is a segmentation fault."""
    handle = getattr(viewer, "viewer", None)
    if handle is None:
        return
    try:
        handle.close()
    except Exception as exc:
        print(f"fosc-mj: warning: the viewer did not close cleanly ({type(exc).__name__})", file=sys.stderr)
    for thread in threads:
        thread.join(timeout=10.0)
        if thread.is_alive():
            print("fosc-mj: warning: the viewer's window did not close within 10 s", file=sys.stderr)
