"""`fosc-mj report`: the results tables of the docs, regenerated from runs as Markdown.

A table (`tables.TABLES`) declares the runs it needs (`Table.runs`: key -> scenario and
controller) and renders their metrics (`Table.render`); `generate` runs every run the requested
tables need once (deduplicated across tables, optionally in a process pool: the numbers do not
depend on the worker count, every run being seeded) and renders them. Labels such as "limit
cycle" come from each run's `outcome`; tables hold no wall times.

The docs hold the output between markers (`blocks`):

    <!-- fosc-mj report: NAME -->
    ...
    <!-- end -->

`fosc-mj report --write` rewrites every such block of README.md and docs/*.md, `--check` compares
them (`documents`, `refresh`).
"""

from fosc_mj.experiments.report.blocks import Block, find_blocks, replace_blocks
from fosc_mj.experiments.report.regenerate import documents, generate, refresh
from fosc_mj.experiments.report.tables import TABLES

__all__ = ["TABLES", "Block", "documents", "find_blocks", "generate", "refresh", "replace_blocks"]
