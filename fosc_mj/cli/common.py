"""What the commands share: exit codes, signal handling, output paths, scenario arguments, progress."""

from __future__ import annotations

import argparse
import signal
import sys
import time
import warnings
from typing import TYPE_CHECKING

from fosc_mj import outputs
from fosc_mj.scenario import SCENARIOS

if TYPE_CHECKING:
    from fosc_mj.sim.metrics import Metrics

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
INTERRUPT_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
# the reader of stdout went away (`fosc-mj list | head -1`): 128 + SIGPIPE, as a shell tool it kills
EXIT_CLOSED_PIPE = 128 + signal.SIGPIPE
received_signal = [signal.SIGINT]
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
AUTO = "<auto>"  # an output flag given without a path: a name from the scenario and controller
# Bytes of recording per sample (measured: ARC streamed in 10 s chunks, every series and the 50 Hz scene,
# ~330 B), with a margin: --save is refused before the run where the folder has less free space.
RECORDING_BYTES_PER_SAMPLE = 512
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
TABLE_SUFFIXES = (".csv", ".json")
VIDEO_SUFFIXES = (".mp4",)


def output_path(value: str | None, flag: str, label: str, stem: str, suffixes: tuple[str, ...]) -> str | None:
    """The file an output flag names, resolved and checked before any work (fosc_mj.outputs):
    runs/<stem><suffix> for a flag given without a path, <folder>/<stem><suffix> for a folder
    (<stem><suffix> one plain file name, so the file stays inside that folder)."""
    from fosc_mj.names import default_file_name

    if value is None:
        return None
    value = "runs/" if value == AUTO else value
    default_name = default_file_name(stem, suffixes[0])
    return str(outputs.resolve(value, flag=flag, label=label, default_name=default_name, suffixes=suffixes))


def report_written(pairs) -> None:
    """A "written to" line for each output that exists under its final name, a warning for one that does not."""
    for label, path in pairs:
        if not path:
            continue
        if outputs.written(path):
            print(f"{label} written to {path}")
        else:
            print(f"fosc-mj: warning: no {label} was written ({path})", file=sys.stderr)


def terminate(signum, frame):  # SIGTERM stops a run like Ctrl-C does: what exists is kept
    received_signal[0] = signum
    raise KeyboardInterrupt


def add_scenario_arguments(p: argparse.ArgumentParser, *, effects: bool = True) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help=f"a name ({', '.join(SCENARIOS)}) or a scenario .toml file (default: paper)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override any field, e.g. --set arc.k1=25 --set plant.coulomb_cart1_n=1.5 --set duration_s=5",
    )
    if effects:
        p.add_argument(
            "--effect",
            action="append",
            default=[],
            metavar="NAME[:KEY=VALUE,...]",
            help="add an engine effect, e.g. --effect hard_stiction --effect motor_lag:time_constant_s=0.01",
        )
    p.add_argument("--duration-s", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def scenario_from_args(args: argparse.Namespace):
    from fosc_mj.scenario import apply_settings, resolve
    from fosc_mj.scenario.plausibility import implausible

    scenario = resolve(args.scenario or "paper")
    scenario = apply_settings(scenario, args.set)
    fixed = getattr(args, "effect", None)  # run/compare: effects held fixed (stress sweeps its own axes)
    if fixed:
        scenario = scenario.replace(effects={**scenario.effects, **parse_effects(fixed)})
    changes = {}
    if args.duration_s is not None:
        changes["duration_s"] = args.duration_s
    if args.seed is not None:
        changes["seed"] = args.seed
    scenario = scenario.replace(**changes) if changes else scenario
    for line in implausible(scenario):  # valid, so it runs; the likely slip is said first
        warnings.warn(line, stacklevel=2)
    return scenario


def parse_effects(items: list[str]) -> dict:
    """`--effect NAME[:key=value,key=value]` items: values are TOML literals (fosc_mj.scenario.assignments)."""
    from fosc_mj.scenario.assignments import parse_assignment

    effects = {}
    for item in items:
        name, _, params = item.partition(":")
        invalid = f"--effect {item!r} is invalid; allowed: NAME or NAME:key=value,key=value"
        pairs = (parse_assignment(pair, error=invalid) for pair in filter(None, params.split(",")))
        effects[name.strip()] = {pair.key: pair.value for pair in pairs}
    return effects


class ProgressBar:
    """A one-line progress bar on stderr, for a terminal only, shown once a run takes over 1 s."""

    def __init__(self, label: str, duration_s: float):
        self.label, self.duration_s, self.start = label, duration_s, time.perf_counter()
        self.enabled = sys.stderr.isatty()

    def __call__(self, result, rows: int) -> None:
        elapsed = time.perf_counter() - self.start
        if not self.enabled or elapsed < 1.0:
            return
        t = rows * result.control_period_s
        done = min(1.0, t / self.duration_s)
        eta = elapsed * (1 - done) / max(done, 1e-9)
        bar = "#" * int(30 * done)
        sys.stderr.write(f"\r{self.label:10s} [{bar:30s}] {100 * done:5.1f} %  t = {t:6.2f} s  eta {eta:4.1f} s")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and time.perf_counter() - self.start >= 1.0:
            sys.stderr.write("\r" + " " * 80 + "\r")


def chain_progress(*callbacks):
    active = [c for c in callbacks if c is not None]
    if not active:
        return None

    def progress(result, rows):
        for callback in active:
            callback(result, rows)

    return progress


# Yao's indices as every command names them (metrics JSON key in brackets); docs/glossary.md
# holds the same lines (tests/cli/test_show.py checks it), with the metrics JSON keys and their units.
INDICES = (
    ("L2[e]", "sqrt(mean(z1^2)) over the run, z1 = y1 - y_d the tracking error (e_rms_m)"),
    ("e_M", "max |z1| over the run (e_max_m)"),
    ("e_F", "max |z1| over the final window, the last final_window_s seconds (e_final_max_m)"),
    ("L2[u]", "sqrt(mean(u^2)) of the applied (saturated) control u (u_rms_v)"),
    ("u_M", "max |u| (u_max_v)"),
    ("c_u", "L2[delta u] / L2[u] with delta u(j) = u(j) - u(j-1): how much u chatters (c_u)"),
    ("saturation", "the share of samples whose command exceeded the voltage limit (saturation_fraction)"),
    (
        "outcome",
        "tracking, limit_cycle (in the final window over half the samples saturate and the command "
        "reverses at least twice) or diverged (the run stopped on its divergence check)",
    ),
)
GLOSSARY = "glossary (docs/glossary.md):\n" + "\n".join(f"  {term:10s} {meaning}" for term, meaning in INDICES)


def format_metrics(scenario: str, controller: str, m: Metrics, *, has_estimates: bool = True) -> str:
    """The summary line of a run, in the glossary's names, with `metric_warnings` at its end; the
    theta_hat line only for a controller that estimates theta."""
    mm = 1e3
    bounds = f"theta_hat in bounds: {m.theta_hat_in_bounds}, " if has_estimates else ""
    line = (
        f"{scenario} / {controller}: L2[e] {m.e_rms_m * mm:.4f} mm, e_M {m.e_max_m * mm:.4f} mm, "
        f"e_F (last {m.e_final_window_s:g} s) {m.e_final_max_m * mm:.4f} mm, "
        f"L2[u] {m.u_rms_v:.3f} V, u_M {m.u_max_v:.3f} V, c_u {m.c_u:.4f}, "
        f"saturated {100 * m.saturation_fraction:.1f} %, outcome {m.outcome}, {bounds}"
        f"{m.steps} steps in {m.wall_time_s:.3g} s"
    )
    from fosc_mj.run.compare import metric_warnings

    notes = metric_warnings(m)
    return line + "".join(f"; warning: {note}" for note in notes)


def installed_command(name: str) -> str:
    """How the user types `name` (a console script installed beside this Python, e.g. rerun):
    the bare name where the shell finds this one, else its path (relative to here when below)."""
    import os
    import shutil
    from pathlib import Path

    beside = Path(sys.executable).with_name(name)
    found = shutil.which(name)
    if found and Path(found).resolve() == beside.resolve():
        return name
    try:
        relative = os.path.relpath(beside)
    except ValueError:  # another drive
        return str(beside)
    return str(beside) if relative.startswith("..") else relative


def render_video(path, scenario, result, *, label: str, quiet: bool = False) -> None:
    """The MP4 of a finished run, with a progress bar on a terminal; Ctrl-C stops it at the last
    whole frame, says what the file holds, and goes on as an interrupt (exit 130)."""
    from fosc_mj.teaching.replay import frame_count, write_video

    total = frame_count(result)
    start = time.perf_counter()
    shown = sys.stderr.isatty() and not quiet

    def progress(done: int) -> None:
        if shown and (done % 10 == 0 or done == total):
            rate = done / max(time.perf_counter() - start, 1e-9)
            bar = "#" * int(30 * done / total)
            sys.stderr.write(f"\rvideo      [{bar:30s}] {done}/{total} frames  {rate:5.1f} frames/s")
            sys.stderr.flush()

    try:
        write_video(path, scenario, result, label=label, progress=progress)
    except KeyboardInterrupt as exc:
        if shown:
            sys.stderr.write("\n")
        print(f"fosc-mj: video stopped: {exc}" if str(exc) else "fosc-mj: video stopped", file=sys.stderr)
        raise
    if shown:
        sys.stderr.write("\r" + " " * 80 + "\r")
