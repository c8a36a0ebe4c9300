"""docs/demos.md: every demo's note at its default duration, as the demos compute it."""

from __future__ import annotations

import shutil
from pathlib import Path

from fosc_mj.teaching.demo import DEMOS, run_demo

# where `make docs` puts each demo's figure, relative to docs/ (generated, not committed)
FIGURES_DIR = Path("generated") / "demos"

DOCS_PAGE_HEADER = """# Teaching demos

`fosc-mj demo NAME` runs one demo headless and writes `runs/demo_NAME.rrd` (the note below as its
first panel), `runs/demo_NAME.png` and `runs/demo_NAME.md` (the note); it prints the note too. The
[tutorial notebook](tutorial.ipynb) runs the same demos with their notes inline.

Each section is a demo's note for its default duration, every number in it computed from the
demo's runs; `tests/teaching/test_demo_NAME.py` asserts each claim on that run and that this page quotes
the note as the run computes it. Regenerate the page with
`.venv/bin/python -m fosc_mj.teaching.demos > docs/demos.md`; `make docs` draws the figures.

## The lab: turn the knobs yourself

`fosc-mj lab` (the `fosc-mj[lab]` extra, Bokeh) serves a page on `http://127.0.0.1:5006/`, reachable
from this machine only, and opens it in a browser (`--no-browser` does not; `--port` moves it).
Pick a scenario and controllers, or one of the demos below, which brings its runs and its note.
Then move the knobs:

- each gain of one controller, from a tenth to ten times its value (ARC's six adaptation rates
  move together);
- an effect and its magnitude, within the range the effect allows;
- the duration, and any other `--set` assignment typed as on the command line.

Each change runs the compiled loop again, a 5 s run in some tens of milliseconds. The page then
draws z1 (mm), u (V) and the estimates theta_hat of every run side by side, with each run's
outcome, RMS z1, e_F and saturation, and a link that downloads the runs as one Rerun recording.
A bad value gets the command line's own one-line message, and the plots keep the last good runs.
One change costs at most 600,000 engine steps and 300,000 control periods,
all its runs together (every controller for 20 s at the default 1 ms is 140,000); changes made
while runs are under way run once, with the latest knobs. Ctrl-C or SIGTERM stops the server at once, mid-run too.

The server can stay open beside other pages. It answers only requests for `127.0.0.1` or
`localhost` (not another name that resolves here), refuses what another site's page sends by
itself (an image, a frame, a script; a click on a link is let through), signs its sessions with a
key made at start (a session id a client picks is refused), takes websockets from its own page
only whatever `BOKEH_ALLOW_WS_ORIGIN` says, runs nothing before the page's websocket has
connected, and deletes only its own recordings, in its own temporary folder.
`tests/teaching/test_lab.py` drives the page in headless Chromium: it checks that the RMS shown is
the run's own, moves a gain slider and checks that the RMS changes;
`tests/teaching/test_lab_server.py` holds each of the server's refusals over raw HTTP.
"""


def docs_section(name: str, note: str) -> str:
    """A demo's section of docs/demos.md: its name, summary and command, its figure, then its note
    one heading level down."""
    body = "\n".join("##" + line if line.startswith("# ") else line for line in note.rstrip("\n").splitlines())
    figure = (FIGURES_DIR / f"demo_{name}.png").as_posix()
    image = f"![the figure of `fosc-mj demo {name}`]({figure})"
    return f"## {name}: {DEMOS[name].summary}\n\n`fosc-mj demo {name}`\n\n{image}\n\n{body}\n"


def docs_page(out_dir: str | Path, docs_dir: str | Path | None = None) -> str:
    """docs/demos.md: every demo run at its default duration (its files written into `out_dir`).
    With `docs_dir`, each demo's figure is copied to where the page shows it (FIGURES_DIR in it)."""
    sections = []
    for name in DEMOS:
        output = run_demo(name, out_dir=out_dir)
        if docs_dir is not None:
            target = Path(docs_dir) / FIGURES_DIR / output.figure.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(output.figure, target)
        sections.append(docs_section(name, output.note))
    return DOCS_PAGE_HEADER + "\n" + "\n".join(sections)


