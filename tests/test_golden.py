"""Every scenario x controller (soft and hard stiction), every effect and one recording give the
numbers pinned in tests/golden/behaviour.json, bit for bit."""

from __future__ import annotations

import json
import math

import pytest

from tests import golden


@pytest.fixture(scope="module")
def pinned() -> dict:
    return json.loads(golden.GOLDEN_FILE.read_text())


@pytest.fixture(scope="module")
def current() -> dict:
    return json.loads(json.dumps(golden.collect()))  # the same JSON round trip as the pinned file


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


@pytest.mark.slow
def test_every_run_gives_the_pinned_metrics_bit_for_bit(pinned, current):
    assert sorted(current["runs"]) == sorted(pinned["runs"])
    changed = [
        f"{run}.{key}: {pinned['runs'][run].get(key)!r} -> {values.get(key)!r}"
        for run, values in current["runs"].items()
        for key in sorted(set(values) | set(pinned["runs"][run]))
        if not _same(values.get(key), pinned["runs"][run].get(key))
    ]
    assert not changed, "\n".join(changed[:20])


@pytest.mark.slow
def test_the_recording_holds_the_pinned_series_bit_for_bit(pinned, current):
    assert current["recording"] == pinned["recording"]
