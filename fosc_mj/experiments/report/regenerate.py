"""Run what the requested tables need, once each, and render them; find and refresh the docs' blocks."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterable
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.experiments.parallel import check_workers, parallel_map
from fosc_mj.experiments.report.blocks import find_blocks, replace_blocks
from fosc_mj.experiments.report.tables import FIGURES, TABLES, Job
from fosc_mj.inputs import read_bounded
from fosc_mj.scenario import to_dict
from fosc_mj.sim.metrics import Metrics


def _key(job: Job) -> str:
    scenario, controller = job
    return json.dumps({"controller": controller, "scenario": to_dict(scenario)}, sort_keys=True)


def _metrics(job: Job) -> Metrics:
    """The run's metrics without its wall time (no table holds one); a run that raised is
    `Metrics.failed` (outcome diverged, its message in `error`)."""
    from fosc_mj.run.single import run_scenario

    scenario, controller = job
    try:
        return run_scenario(scenario, controller).metrics.without_wall_time()
    except FoscError as exc:
        return Metrics.failed(str(exc), final_window_s=scenario.final_window_s)


def check_names(names: Iterable[str]) -> list[str]:
    names = list(names)
    for name in names:
        if name not in TABLES:
            raise unknown_name("report table", name, TABLES)
    return names


def generate(
    names: Iterable[str],
    *,
    workers: int = 1,
    on_run: Callable[[int, int], None] | None = None,
    figures: str | Path | None = None,
) -> dict:
    """name -> the table's Markdown, for every name; each distinct run once, on `workers` processes.
    With `figures` (a folder), a table that draws a figure (`FIGURES`) writes FOLDER/NAME.png."""
    names = check_names(names)
    check_workers(workers, required=True)  # every core is the map's default; a report's is one worker
    wanted = {name: TABLES[name].runs() for name in names}
    jobs: dict[str, Job] = {}
    for runs in wanted.values():
        for job in runs.values():
            jobs.setdefault(_key(job), job)
    keys = list(jobs)
    results: dict[str, Metrics] = {}
    with contextlib.closing(parallel_map(_metrics, list(jobs.values()), workers=workers)) as mapped:
        for i, (key, metrics) in enumerate(zip(keys, mapped, strict=True), start=1):
            results[key] = metrics
            if on_run:
                on_run(i, len(keys))
    out = {}
    for name, runs in wanted.items():
        metrics = {k: results[_key(j)] for k, j in runs.items()}
        out[name] = TABLES[name].render(metrics)
        if figures is not None and name in FIGURES:
            FIGURES[name](metrics, outputs.folder(figures, flag="--figures") / f"{name}.png")
    return out


MAX_PAGE_BYTES = 4 * 1024 * 1024  # the longest page here is ~40 KiB


def read_page(path: Path) -> str:
    """A page's text: a regular UTF-8 file of at most MAX_PAGE_BYTES, else a one-line error."""
    allowed = f"allowed: a UTF-8 Markdown page of at most {MAX_PAGE_BYTES} bytes"
    raw = read_bounded(path, MAX_PAGE_BYTES, what="page", allowed=allowed)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"page {str(path)!r} is not UTF-8 text (byte {exc.start}); {allowed}") from None


def documents(root: str | Path) -> list[Path]:
    """README.md and docs/*.md under `root`, the pages that hold report blocks."""
    root = Path(root)
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    return [p for p in pages if p.is_file()]


def refresh(
    root: str | Path,
    *,
    write: bool,
    names: Iterable[str] | None = None,
    workers: int = 1,
    on_run: Callable[[int, int], None] | None = None,
    figures: str | Path | None = None,
) -> list[str]:
    """Regenerate every block of the pages under `root` (only those of `names`, if given) and
    return `PAGE: NAME` for each block whose text differs; with `write`, rewrite those pages."""
    pages = {path: read_page(path) for path in documents(root)}
    found = {path: find_blocks(text, str(path)) for path, text in pages.items()}
    for path, blocks in found.items():
        for block in blocks:
            if block.name not in TABLES:
                raise ConfigError(f"{path}: report block {block.name!r} names no table; allowed: {', '.join(TABLES)}")
    used = {b.name for blocks in found.values() for b in blocks}
    selected = check_names(names) if names else sorted(used)
    bodies = generate([n for n in selected if n in used], workers=workers, on_run=on_run, figures=figures)
    stale = []
    for path, text in pages.items():
        changed = [b.name for b in found[path] if b.name in bodies and b.body != bodies[b.name]]
        stale += [f"{path}: {name}" for name in changed]
        if write and changed:
            outputs.write_text(path, replace_blocks(text, bodies, str(path)), label="page")
    return stale
