"""Property-based tests of the BVH reader (hypothesis): mutated valid files.

Every mutation of a valid file (truncation at any byte; tokens or lines deleted, duplicated or
replaced; garbage bytes inserted; counts changed) must give either a valid ``BvhData`` (which
then writes and reads back the same) or a ``BvhError`` whose message is one line, starts with
the path exactly as given (here a relative path) and is at most 300 characters; never another
exception nor a warning other than ``BvhWarning``. Deterministic (``derandomize=True``) and
bounded to about 30 s in all.
"""

from __future__ import annotations

import collections
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

try:
    import hypothesis
    import hypothesis.configuration
    from hypothesis import HealthCheck, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - depends on the environment
    if os.environ.get("AVERAGE_ACTIONS_REQUIRE_HYPOTHESIS") == "1":
        raise
    pytest.skip("hypothesis is not installed (tools/setup_env.sh installs it into the core "
                "environments; AVERAGE_ACTIONS_REQUIRE_HYPOTHESIS=1 makes this a failure)",
                allow_module_level=True)

# Hypothesis keeps caches; keep them out of the repository.
hypothesis.configuration.set_hypothesis_home_dir(
    os.environ.get("HYPOTHESIS_STORAGE_DIRECTORY")
    or os.path.join(tempfile.gettempdir(), "average-actions-hypothesis"))

from addon.core.bvh import MAX_ABS_VALUE, BvhError, BvhWarning, read_bvh, write_bvh  # noqa: E402
from tests.fixtures import malformed_bvh  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


def _trimmed_take(frames: int = 6) -> bytes:
    """sample_bvh/take_00.bvh with its first frames only (a real skeleton, fast to parse)."""
    text = (REPO / "sample_bvh" / "take_00.bvh").read_bytes()
    head, motion = text.split(b"MOTION\n", 1)
    lines = motion.split(b"\n")
    rows = [ln for ln in lines[2:] if ln.strip()][:frames]
    return head + b"MOTION\n" + f"Frames: {frames}\n".encode() + lines[1] + b"\n" + b"\n".join(rows) + b"\n"


BASES = {
    "small": malformed_bvh.SMALL,
    "take": _trimmed_take(),
    "crlf": malformed_bvh.SMALL.replace(b"\n", b"\r\n"),
    "deep": malformed_bvh.deep_hierarchy(40, frames=3),
    "wide": malformed_bvh.wide_hierarchy(30, frames=3),
}

# Replacement tokens: keywords, braces, numbers in and out of range, non-numbers, Unicode digits.
POOL = [
    b"HIERARCHY", b"ROOT", b"JOINT", b"End", b"Site", b"OFFSET", b"CHANNELS", b"MOTION", b"Frames:",
    b"Frame", b"Time:", b"{", b"}", b"{}", b"Xrotation", b"Yposition", b"zrotation", b"Wrotation",
    b"0", b"3", b"6", b"7", b"-1", b"1e6", b"1e7", b"1e308", b"1e999", b"-0.0", b"1e-300", b"nan",
    b"-inf", b"Infinity", b"1,5", b"--1", b"0x10", b"1_0", b".", b"e5", b"Hips", b"Left Arm",
    "\u00b2".encode(), "\u0665\u0660".encode(), "\uff11".encode(), b"\xe9", b"\x00", b"\xff\xfe",
    b"\r", b"\n", b"\r\n", b"\t", b"A" * 5000, b"9" * 500,
]

_TOKEN = re.compile(rb"\S+")
_COUNT = re.compile(rb"(?<=Frames: )[0-9]+|(?<=CHANNELS )[0-9]+|(?<=Frames:)[0-9]+")

OUTCOMES: collections.Counter = collections.Counter()

FUZZ = settings(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.fixture(scope="module")
def where(tmp_path_factory):
    """A file for the mutated bytes, and the relative path (from the current folder) to give."""
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "mutated.bvh"
    return path, os.path.relpath(path)


def check(data: bytes, where, test: str) -> str:
    """Read ``data``; assert the contract; return "valid" or "error"."""
    path, given = where
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning (overflow ...) fails the test
        warnings.simplefilter("ignore", BvhWarning)
        try:
            result = read_bvh(given)
        except BvhError as exc:
            message = str(exc)
            assert message.startswith(f"{given}, line ") or message.startswith(f"{given}: "), message
            assert len(message.splitlines()) == 1 and "\r" not in message and "\n" not in message
            assert len(message) <= 300, message
            assert exc.path == given and exc.line >= 0
            OUTCOMES[(test, "error")] += 1
            return "error"
    motion = result.motion
    assert motion.shape == (result.n_frames, result.n_channels) and result.n_frames >= 1
    assert np.all(np.abs(motion) <= MAX_ABS_VALUE)
    assert len(set(result.joint_names)) == len(result.joints)
    assert all(-1 <= j.parent < i for i, j in enumerate(result.joints))
    assert 1e-5 <= result.frame_time <= 10.0
    for joint in result.joints:
        rotations = [c for c in joint.channels if c.endswith("rotation")]
        assert len(rotations) in (0, 3)
    # A file that reads writes back and reads the same.
    out = path.with_name("written.bvh")
    write_bvh(out, result)
    back = read_bvh(out)
    assert back.joint_names == result.joint_names and back.parents == result.parents
    np.testing.assert_array_equal(back.motion, result.motion)
    OUTCOMES[(test, "valid")] += 1
    return "valid"


# ------------------------------------------------------------------------------- mutations


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


@st.composite
def mutated(draw, ops=None, max_ops=3):
    """A base file with one to ``max_ops`` mutations."""
    data = BASES[draw(st.sampled_from(sorted(BASES)))]
    ops = ops or sorted(MUTATIONS)
    for _ in range(draw(st.integers(1, max_ops))):
        data = MUTATIONS[draw(st.sampled_from(ops))](draw, data)
    return data


def _truncate(draw, data):
    return data[: draw(st.integers(0, len(data)))]


def _token_span(draw, data):
    spans = [m.span() for m in _TOKEN.finditer(data)]
    if not spans:
        return None
    return spans[draw(st.integers(0, len(spans) - 1))]


def _delete_token(draw, data):
    span = _token_span(draw, data)
    return data if span is None else data[: span[0]] + data[span[1]:]


def _duplicate_token(draw, data):
    span = _token_span(draw, data)
    if span is None:
        return data
    return data[: span[1]] + b" " + data[span[0]:span[1]] + data[span[1]:]


def _replace_token(draw, data):
    span = _token_span(draw, data)
    new = draw(st.sampled_from(POOL) | st.binary(min_size=1, max_size=8))
    return data if span is None else data[: span[0]] + new + data[span[1]:]


def _line_index(draw, lines):
    return draw(st.integers(0, len(lines) - 1))


def _delete_line(draw, data):
    lines = _lines(data)
    del lines[_line_index(draw, lines)]
    return b"\n".join(lines)


def _duplicate_line(draw, data):
    lines = _lines(data)
    i = _line_index(draw, lines)
    lines.insert(i, lines[i])
    return b"\n".join(lines)


def _swap_lines(draw, data):
    lines = _lines(data)
    i, j = _line_index(draw, lines), _line_index(draw, lines)
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


def _insert_garbage(draw, data):
    at = draw(st.integers(0, len(data)))
    return data[:at] + draw(st.binary(min_size=1, max_size=24)) + data[at:]


def _flip_byte(draw, data):
    if not data:
        return data
    at = draw(st.integers(0, len(data) - 1))
    return data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1:]


def _change_count(draw, data):
    spans = [m.span() for m in _COUNT.finditer(data)]
    if not spans:
        return data
    start, end = spans[draw(st.integers(0, len(spans) - 1))]
    old = int(data[start:end])
    new = draw(st.sampled_from([old + 1, old - 1, 0, old * 2, 10 ** 15]) | st.integers(0, 400))
    return data[:start] + str(max(new, 0)).encode() + data[end:]


_NUMBER = re.compile(rb"(?<![^\s])-?[0-9]+(?:\.[0-9]+)?(?![^\s])")


def _perturb_number(draw, data):
    """Replace a number by another valid one (the file mostly stays valid)."""
    spans = [m.span() for m in _NUMBER.finditer(data)]
    if not spans:
        return data
    start, end = spans[draw(st.integers(0, len(spans) - 1))]
    value = draw(st.floats(-1e6, 1e6, allow_nan=False) | st.integers(-1000, 1000))
    return data[:start] + repr(value).encode() + data[end:]


def _insert_whitespace(draw, data):
    at = draw(st.integers(0, len(data)))
    space = draw(st.sampled_from([b" ", b"\t", b"\n", b"\r\n", b"\r", b"\n\n", b"\x0b"]))
    return data[:at] + space + data[at:]


MUTATIONS = {
    "truncate": _truncate, "delete_token": _delete_token, "duplicate_token": _duplicate_token,
    "replace_token": _replace_token, "delete_line": _delete_line, "duplicate_line": _duplicate_line,
    "swap_lines": _swap_lines, "insert_garbage": _insert_garbage, "flip_byte": _flip_byte,
    "change_count": _change_count, "perturb_number": _perturb_number,
    "insert_whitespace": _insert_whitespace,
}


# ------------------------------------------------------------------------------------ tests


def test_bases_are_valid(where):
    for name, data in BASES.items():
        assert check(data, where, "bases") == "valid", name


@settings(FUZZ, max_examples=2000)
@hypothesis.given(data=mutated())
def test_any_mutation(where, data):
    check(data, where, "any")


@settings(FUZZ, max_examples=600)
@hypothesis.given(data=mutated(ops=["truncate"], max_ops=1))
def test_truncation_at_any_byte(where, data):
    check(data, where, "truncate")


@settings(FUZZ, max_examples=600)
@hypothesis.given(data=mutated(ops=["replace_token", "change_count"]))
def test_tokens_and_counts(where, data):
    check(data, where, "tokens")


@settings(FUZZ, max_examples=600)
@hypothesis.given(data=mutated(ops=["insert_garbage", "flip_byte"], max_ops=4))
def test_garbage_bytes(where, data):
    check(data, where, "garbage")


@settings(FUZZ, max_examples=400)
@hypothesis.given(data=mutated(ops=["perturb_number", "insert_whitespace"], max_ops=4))
def test_mostly_benign_mutations(where, data):
    check(data, where, "benign")


@settings(FUZZ, max_examples=300)
@hypothesis.given(data=st.binary(max_size=2000))
def test_random_bytes(where, data):
    check(data, where, "random")


def test_outcomes_are_mixed():
    """The mutations reach both outcomes (a fuzzer that only makes errors tests little)."""
    if not OUTCOMES:
        pytest.skip("the fuzz tests did not run in this session")
    valid = sum(n for (test, kind), n in OUTCOMES.items() if kind == "valid" and test != "bases")
    errors = sum(n for (test, kind), n in OUTCOMES.items() if kind == "error")
    print("fuzz outcomes:", dict(sorted(OUTCOMES.items())))
    assert valid > 0 and errors > 0
