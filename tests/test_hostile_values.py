"""Every field of every registered scenario, set to a hostile value (a bool, a string, NaN, inf,
huge, tiny, negative, an integer beyond 64 bits, a long or empty list, a table), either runs or
fails with one short `FoscError` line: the schema's ranges, not a traceback, decide."""

from __future__ import annotations

import contextlib
import io
import math
import os

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from fosc_mj import cli
from fosc_mj.errors import FoscError
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, from_dict, to_dict

MAX_MESSAGE_CHARS = 300
# a scenario that runs gets this long: enough to step every loop stage, short enough for many examples
DURATION_S = 0.02


def _fields(document: dict, prefix: tuple = ()) -> list[tuple]:
    """Every leaf of a scenario document as a key path (("arc", "k1"), ("reference", "move_s"), ...)."""
    out = []
    for key, value in document.items():
        if isinstance(value, dict) and value:
            out += _fields(value, (*prefix, key))
        else:
            out.append((*prefix, key))
    return out


DOCUMENTS = {name: to_dict(scenario) for name, scenario in SCENARIOS.items()}
FIELDS = sorted({(name, path) for name, doc in DOCUMENTS.items() for path in _fields(doc)})

HOSTILE = st.one_of(
    st.sampled_from(
        [
            True,
            False,
            "x",
            "",
            math.nan,
            math.inf,
            -math.inf,
            0,
            -1,
            0.0,
            -0.0,
            5e-324,
            1e-300,
            1e300,
            1.7976931348623157e308,
            2**64 + 1,
            -(2**63),
            10**400,
            [],
            [1.0],
            [0.0] * 7,
            [1e300] * 3,
            {},
            {"a": 1},
        ]
    ),  # fmt: skip
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=20),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
)


def _with(document: dict, path: tuple, value: object) -> dict:
    out = dict(document)
    node = out
    for key in path[:-1]:
        node[key] = dict(node[key])
        node = node[key]
    node[path[-1]] = value
    return out


def _runs_or_is_one_short_line(field: tuple, value: object) -> None:
    name, path = field
    document = _with(DOCUMENTS[name], path, value)
    if path != ("duration_s",):
        document["duration_s"] = DURATION_S
    try:
        run = run_scenario(from_dict(document))
    except FoscError as exc:
        message = str(exc)
        assert message and "\n" not in message and len(message) < MAX_MESSAGE_CHARS, (path, value, message)
        return
    assert run.result.samples >= 0 and isinstance(run.metrics.outcome, str)


# derandomized: the same examples every run (CI never fails by chance); 40,000 random ones passed.
# The fast tier draws 300 of them, the slow tier 3000.
@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELDS), value=HOSTILE)
def test_a_hostile_value_in_any_field_runs_or_is_one_short_line(field, value):
    _runs_or_is_one_short_line(field, value)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELDS), value=HOSTILE)
def test_a_hostile_value_in_any_field_runs_or_is_one_short_line_over_3000_examples(field, value):
    _runs_or_is_one_short_line(field, value)


def _leaf(document: dict, path: tuple) -> object:
    for key in path:
        document = document[key]
    return document


def _numeric(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


NUMERIC_FIELDS = sorted((name, path) for name, path in FIELDS if _numeric(_leaf(DOCUMENTS[name], path)))
HUGE_INTEGERS = st.one_of(
    st.integers(min_value=2**53, max_value=2**80),
    st.integers(min_value=-(2**80), max_value=-(2**53)),
    st.sampled_from([2**63 - 1, 2**63, 2**64 + 1, -(2**63) - 1, 10**400, -(10**400)]),
)


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(NUMERIC_FIELDS), value=HUGE_INTEGERS)
@example(field=("paper", ("duration_s",)), value=2**64 + 1)  # the reference's plausibility check once cast it
@example(field=("paper", ("seed",)), value=2**64 + 1)
@example(field=("sinusoid", ("reference", "frequency_hz")), value=2**63)
def test_a_huge_integer_in_any_numeric_field_is_one_line_through_the_command_line(field, value, tmp_path_factory):
    """The command's own path (`--set`, the plausibility warnings, the memory check), not only the
    schema's: an integer no int64 or float holds is a value like any other."""
    name, path = field
    key = ".".join(path)
    argv = ["run", name, "--set", f"{key}={value}", "--quiet"]
    if path != ("duration_s",):
        argv += ["--duration-s", str(DURATION_S)]
    folder = tmp_path_factory.mktemp("huge")  # where a run would write its outputs, had it any
    err = io.StringIO()
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = cli.main(argv)
    finally:
        os.chdir(cwd)
    lines = [line for line in err.getvalue().splitlines() if line.startswith("fosc-mj: error:")]
    assert code in (0, 2, 3), (key, value, code, err.getvalue()[-500:])
    if code == 2:
        assert len(lines) == 1 and len(lines[0]) < MAX_MESSAGE_CHARS + 20, (key, value, err.getvalue())
