"""`python -m fosc_mj.teaching.demos > docs/demos.md`: the docs page of every shipped demo."""

import tempfile

from fosc_mj.teaching.demos import DEMOS  # noqa: F401  (registers the shipped demos)
from fosc_mj.teaching.page import docs_page

with tempfile.TemporaryDirectory() as folder:
    print(docs_page(folder), end="")
