"""CDR compatibility of fts_msgs' Rust types with rclpy, both directions, without DDS.

rclpy -> Rust is msgs/tests/golden_cdr.rs on the committed golden files; here:
- the committed golden files still are what this rclpy produces (data bytes; padding is
  uninitialised in rclpy's output and excluded, see tests/golden/cdr_layout.py);
- Rust -> rclpy: the Rust test writes its own encodings (FTS_WRITE_RUST_CDR), and rclpy's
  `deserialize_message` must turn each into the golden value, field by field.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

import cdr_layout
import golden_values as gv
from conftest import REPO_DIR, TESTS_DIR

GOLDEN = TESTS_DIR / "golden"
ALL = gv.STANDARD + gv.FTS


def ids(builders):
    return [b.__name__ for b in builders]


@pytest.fixture(scope="module")
def rust_encodings(tmp_path_factory):
    # tests/run_all.sh has cargo test write them already (FTS_RUST_CDR_DIR); else run the test.
    ready = os.environ.get("FTS_RUST_CDR_DIR")
    if ready and all((Path(ready) / gv.file_name(b)).is_file() for b in ALL):
        return Path(ready)
    out = tmp_path_factory.mktemp("rust_cdr")
    env = dict(os.environ, FTS_WRITE_RUST_CDR=str(out))
    cmd = ["cargo", "test", "--quiet", "-p", "fts_msgs", "--test", "golden_cdr"]
    if os.environ.get("FTS_CARGO_PROFILE") == "release":
        cmd.append("--release")
    if os.environ.get("FTS_NET_ISOLATION") == "netns":
        cmd.append("--offline")  # no network in the namespace
    r = subprocess.run(
        cmd,
        cwd=REPO_DIR, env=env, capture_output=True, text=True, timeout=900,
    )
    assert r.returncode == 0, f"cargo test -p fts_msgs --test golden_cdr failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return out


@pytest.mark.parametrize("builder", ALL, ids=ids(ALL))
def test_committed_golden_matches_rclpy(builder):
    """rclpy (this venv or your ROS 2) still serializes the golden value to the committed bytes."""
    from rclpy.serialization import serialize_message

    raw = bytes(serialize_message(builder()))
    canon, pad = cdr_layout.encode(builder())
    committed = (GOLDEN / gv.file_name(builder)).read_bytes()
    assert len(committed) == len(raw), "size differs: regenerate with tests/golden/make_golden.py"
    pads = set(pad)
    diff = [i for i in range(len(canon)) if i not in pads and committed[i] != raw[i]]
    assert not diff, f"data bytes differ at offsets {diff[:10]}: regenerate with tests/golden/make_golden.py"


@pytest.mark.parametrize("builder", ALL, ids=ids(ALL))
def test_reference_layout_matches_rclpy(builder):
    """The independent layout encoder agrees with rclpy on every data byte (so its padding map,
    which the Rust test relies on, is right)."""
    from rclpy.serialization import serialize_message

    raw = bytes(serialize_message(builder()))
    canon, pad = cdr_layout.encode(builder())
    pads = set(pad)
    assert len(raw) >= len(canon)
    assert [i for i in range(len(canon)) if i not in pads and raw[i] != canon[i]] == []


@pytest.mark.parametrize("builder", ALL, ids=ids(ALL))
def test_rust_encoding_deserializes_in_rclpy(builder, rust_encodings):
    from rclpy.serialization import deserialize_message, serialize_message

    cls = type(builder())
    rust = (rust_encodings / gv.file_name(builder)).read_bytes()
    assert rust[:4] == b"\x00\x01\x00\x00", "Rust encoding must start with the CDR_LE header"
    from_rust = deserialize_message(rust, cls)
    # Compare with rclpy's own round trip, so float32 fields are compared after the same rounding.
    expected = deserialize_message(serialize_message(builder()), cls)
    assert gv.diff(from_rust, expected) == []
    # And Rust's bytes are exactly the reference layout (zero padding, no tail).
    canon, _ = cdr_layout.encode(builder())
    assert rust == canon


def test_fts_msgs_registered_in_ament_index():
    """`ros2 interface list` and rosidl find fts_msgs' messages through the ament index."""
    from ament_index_python.packages import get_resource

    content, _ = get_resource("rosidl_interfaces", "fts_msgs")
    listed = set(content.split())
    for b in gv.FTS:
        pkg, name = b.__name__.split("__")
        assert f"msg/{name}.msg" in listed or f"msg/{name}.idl" in listed, sorted(listed)
