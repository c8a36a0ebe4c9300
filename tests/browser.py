"""Headless Chromium for the browser tests: Debian's /usr/bin/chromium driven by playwright, with
the flags a closed network and a machine without a GPU need. Where either is missing the test is
skipped with one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# without the networking flags Chromium keeps reaching for Google's hosts; SwiftShader gives the
# Rerun web viewer its WebGL on the CPU
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def sync_playwright():
    """playwright's `sync_playwright`, or a skip saying what is missing."""
    api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not Path(CHROMIUM).exists():
        pytest.skip("no Chromium at /usr/bin/chromium (Debian's chromium package)")
    return api.sync_playwright


def launch(p):
    """A headless Chromium of the playwright instance `p`."""
    return p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
