"""The shipped teaching demos, one module each, registered in this order: `fosc-mj demo NAME` runs
headless and writes runs/demo_NAME.rrd (its note as the recording's first panel),
runs/demo_NAME.png and runs/demo_NAME.md (the note as Markdown). `fosc-mj demo --list` lists them.

Every number a note states is computed from the demo's runs (`facts`, formatted into the note's
text), and every qualitative claim is asserted on the demo's own run by tests/teaching/test_demo_NAME.py.
`python -m fosc_mj.teaching.demos > docs/demos.md` regenerates the docs page."""

import importlib

from fosc_mj.teaching.demo import DEMOS, Built, Demo, DemoOutput, register_demo, run_demo, summary_lines
from fosc_mj.teaching.page import docs_section

# the shipped demos, registered in this order (the order of --list and of the docs page)
SHIPPED = ("why_adapt", "estimates", "backstepping", "friction", "unmatched", "robustness", "sensing")
for _name in SHIPPED:
    importlib.import_module(f"{__name__}.{_name}")

__all__ = [
    "DEMOS",
    "SHIPPED",
    "Built",
    "Demo",
    "DemoOutput",
    "docs_section",
    "register_demo",
    "run_demo",
    "summary_lines",
]
