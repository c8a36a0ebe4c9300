"""`python -m fosc_mj.teaching.demos > docs/demos.md`: the docs page of every shipped demo;
`--figures docs` also puts each demo's figure where the page shows it (`make docs` does)."""

import argparse
import tempfile

from fosc_mj.teaching.demos import DEMOS  # noqa: F401  (registers the shipped demos)
from fosc_mj.teaching.page import docs_page

parser = argparse.ArgumentParser(prog="python -m fosc_mj.teaching.demos", description=__doc__)
parser.add_argument("--figures", metavar="DOCS_DIR", help="the docs folder to put the demo figures under")
args = parser.parse_args()
with tempfile.TemporaryDirectory() as folder:
    print(docs_page(folder, docs_dir=args.figures), end="")
