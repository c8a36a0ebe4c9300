"""A teaching demo: its runs, its figure's panels and the facts its note states (`Built`), its
registration (`Demo`, `DEMOS`, `register_demo`) and what running it writes (`run_demo`).

A demo is one module that builds its runs and registers a `Demo`; `fosc-mj demo NAME`, `--list`
and the docs page read the registry, so a demo registered from outside the package (a plugin, a
course's own module) is run and listed like the shipped ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.registry import Registry
from fosc_mj.run import compare
from fosc_mj.run.single import Run
from fosc_mj.teaching.measures import MM
from fosc_mj.viz.figures import Panel


@dataclass(frozen=True)
class Built:
    """What a demo's builder returns: its runs, the figure's panels (viz.figures.plot_panels) and
    the numbers its note states."""

    runs: dict[str, Run]
    panels: list[Panel]
    facts: dict


@dataclass(frozen=True)
class Demo:
    name: str
    summary: str
    note: str  # Markdown, formatted with the Built's facts
    build: Callable[[float | None, Callable | None], Built]


@dataclass(frozen=True)
class DemoOutput:
    recording: Path
    figure: Path
    note_file: Path
    note: str
    facts: dict
    runs: dict[str, Run]
    panels: list[Panel]


DEMOS: Registry[Demo] = Registry("demo")


def register_demo(demo: Demo) -> Demo:
    """Add `demo` to DEMOS under its name (a new identifier); returns it."""
    return DEMOS.register(demo)


def run_demo(name: str, *, out_dir: str | Path = "runs", duration_s: float | None = None, progress=None) -> DemoOutput:
    demo = DEMOS.lookup(name)
    built = demo.build(duration_s, progress)
    note = demo.note(built.facts)
    out = Path(out_dir)
    # the demo's name and duration travel with its recording: `fosc-mj plot` draws its figure again
    about = {"demo": {"name": name, **({"duration_s": duration_s} if duration_s is not None else {})}}
    rrd = compare.save_recording(built.runs, out / f"demo_{name}.rrd", explanation=note, properties=about)
    from fosc_mj.viz import figures

    png = figures.plot_panels(out / f"demo_{name}.png", built.panels, title=f"demo: {name}")
    md = outputs.write_text(out / f"demo_{name}.md", note, label="note")
    return DemoOutput(rrd, png, md, note, built.facts, built.runs, built.panels)


def summary_lines(output: DemoOutput) -> list[str]:
    """Each run's L2[e] (RMS of z1) and e_F, then the demo's note (what `fosc-mj demo` prints)."""
    lines = []
    for label, run in output.runs.items():
        m = run.metrics
        e_f = m.e_final_max_m * MM
        lines.append(
            f"{label:20s} L2[e] {m.e_rms_m * MM:.4f} mm, e_F {e_f:.4f} mm" + (" (diverged)" if m.diverged else "")
        )
    return [*lines, "", *output.note.rstrip("\n").splitlines()]


