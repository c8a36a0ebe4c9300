"""The documentation site as a reader opens it: built as `make docs` builds it, then opened in
headless Chromium both from disk (site/index.html) and served over HTTP. Every navigation link
opens a page with a heading, and every image on it loads."""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from fosc_mj.teaching.demos import DEMOS
from tests import browser

ROOT = Path(__file__).resolve().parents[1]
# the sources of the images on a page that did not load
BROKEN_IMAGES_JS = "els => els.filter(e => !(e.complete && e.naturalWidth > 0)).map(e => e.src)"


def test_getting_started_lists_every_demo():
    page = (ROOT / "docs" / "getting-started.md").read_text()
    missing = [name for name in DEMOS if f"**{name}**" not in page]
    assert not missing, f"docs/getting-started.md leaves out the demos {missing}"


def test_demos_page_shows_every_demo_figure():
    page = (ROOT / "docs" / "demos.md").read_text()
    for name in DEMOS:
        assert f"](generated/demos/demo_{name}.png)" in page


def _build_site(tmp_path: Path) -> Path:
    """The site of a copy of docs/, with the demo figures drawn into it, as `make docs` builds it."""
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs, ignore=shutil.ignore_patterns("generated", "runs"))
    env = {**os.environ, "RERUN_ANALYTICS": "0", "NO_MKDOCS_2_WARNING": "1"}
    subprocess.run(
        [sys.executable, "-m", "fosc_mj.teaching.demos", "--figures", str(docs)],
        check=True,
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
    )
    config = (ROOT / "mkdocs.yml").read_text()
    config = config.replace("docs_dir: docs\n", f"docs_dir: {docs}\n")
    config = config.replace("site_dir: site\n", f"site_dir: {tmp_path / 'site'}\n")
    (tmp_path / "mkdocs.yml").write_text(config)
    mkdocs = Path(sys.executable).with_name("mkdocs")
    build = [str(mkdocs), "build", "--strict", "--quiet", "-f", str(tmp_path / "mkdocs.yml")]
    subprocess.run(build, check=True, cwd=tmp_path, env=env)
    return tmp_path / "site"


def _check_pages(page, start_url: str) -> list[str]:
    """Every nav link from `start_url`: the pages it opens that lack a heading or hold a broken image."""
    page.goto(start_url)
    hrefs = page.eval_on_selector_all("nav.md-nav a.md-nav__link[href]", "els => els.map(e => e.href)")
    links = sorted({url for url in hrefs if "#" not in url})
    assert len(links) >= 20, links
    problems = []
    for url in links:
        page.goto(url)
        page.wait_for_load_state("load")
        if page.locator("article h1").count() == 0:
            problems.append(f"{url}: no heading (a directory listing?)")
        broken = page.eval_on_selector_all("article img", BROKEN_IMAGES_JS)
        problems += [f"{url}: image {src} does not load" for src in broken]
    return problems


@pytest.mark.slow
def test_site_opens_from_disk_and_served_with_every_image(tmp_path):
    sync_playwright = browser.sync_playwright()
    site = _build_site(tmp_path)
    images = {p.name for p in site.rglob("*.png")}
    assert {f"demo_{name}.png" for name in DEMOS} <= images

    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with sync_playwright() as p:
            chromium = browser.launch(p)
            page = chromium.new_page()
            problems = _check_pages(page, (site / "index.html").as_uri())
            problems += _check_pages(page, f"http://127.0.0.1:{server.server_address[1]}/index.html")
            # the executed notebook shows its figures
            page.goto((site / "tutorial.html").as_uri())
            notebook_images = page.eval_on_selector_all("img", "els => els.filter(e => e.naturalWidth > 0).length")
            chromium.close()
    finally:
        server.shutdown()
    assert not problems, "\n".join(problems)
    assert notebook_images >= 2 * len(DEMOS)
