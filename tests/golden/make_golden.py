#!/usr/bin/env python3
"""Write the golden CDR files: rclpy's serialization of golden_values.py.

Run in the harness environment (after tests/setup_ros_venv.sh):

    . tests/ros_env.sh && "$FTS_PYTHON" tests/golden/make_golden.py [--check]

Writes tests/golden/<pkg>__<Msg>.cdr for every standard type the suite uses
and, when fts_msgs is built, for the fts_msgs types. The files are committed so
that `cargo test -p fts_msgs` (msgs/tests/golden_cdr.rs) runs without ROS.
With --check nothing is written: exits 1 if a committed file differs from
what rclpy produces now.
"""

from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

import cdr_layout  # noqa: E402

import golden_values as gv  # noqa: E402


def builders(require_fts: bool):
    out = list(gv.STANDARD)
    try:
        import fts_msgs.msg  # noqa: F401
    except ImportError as e:
        if require_fts:
            raise SystemExit(f"make_golden: error: fts_msgs is not importable ({e}); run tests/setup_ros_venv.sh and source tests/ros_env.sh")
        print("make_golden: warning: fts_msgs not built, skipping its golden files", file=sys.stderr)
    else:
        out += gv.FTS
    return out


def explain(builder) -> tuple[bytes, int, list[int]]:
    """rclpy's bytes, the true data length and the padding offsets, checked against cdr_layout."""
    msg = builder()
    raw = bytes(serialize_message(msg))
    canon, pad = cdr_layout.encode(msg)
    name = gv.file_name(builder)
    if len(raw) < len(canon):
        raise SystemExit(f"make_golden: error: {name}: rclpy wrote {len(raw)} bytes, the CDR layout needs {len(canon)}")
    pads = set(pad)
    wrong = [i for i in range(len(canon)) if i not in pads and raw[i] != canon[i]]
    if wrong:
        raise SystemExit(f"make_golden: error: {name}: rclpy and cdr_layout disagree at data offsets {wrong[:10]}")
    cls = type(msg)
    d = gv.diff(deserialize_message(raw, cls), deserialize_message(canon, cls))
    if d:
        raise SystemExit(f"make_golden: error: {name}: zero-padded bytes deserialize differently: {d[:5]}")
    return raw, len(canon), pad


def same_data(old: bytes | None, new: bytes, data_len: int, pad: list[int]) -> bool:
    if old is None or len(old) != len(new):
        return False
    pads = set(pad)
    return all(old[i] == new[i] for i in range(data_len) if i not in pads)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    ap.add_argument("--out", default=HERE, help="output folder (default: tests/golden)")
    ap.add_argument("--allow-missing-fts", action="store_true", help="skip fts_msgs types if not built")
    args = ap.parse_args()
    bad = 0
    manifest = [
        "# Written by make_golden.py. One line per golden file:",
        "#   <file> <total bytes> <data bytes> <padding runs start+len, offsets include the 4-byte header>",
        "# rclpy leaves padding bytes uninitialised and may report more bytes than it wrote",
        "# (rmw_fastrtps uses the estimated size); bytes past <data bytes> are that tail.",
    ]
    for b in builders(require_fts=not args.allow_missing_fts):
        raw, data_len, pad = explain(b)
        name = gv.file_name(b)
        path = os.path.join(args.out, name)
        try:
            with open(path, "rb") as f:
                old = f.read()
        except FileNotFoundError:
            old = None
        runs = ",".join(f"{s}+{n}" for s, n in cdr_layout.ranges(pad)) or "-"
        if same_data(old, raw, data_len, pad):
            status = "unchanged"
        elif args.check:
            print(f"make_golden: {path} differs from rclpy's serialization", file=sys.stderr)
            bad += 1
            status = "DIFFERS"
        else:
            with open(path, "wb") as f:
                f.write(raw)
            status = "written"
        manifest.append(f"{name} {len(raw)} {data_len} {runs}")
        print(f"{name:50s} {len(raw):5d} bytes, {data_len:5d} data, {len(pad):3d} padding: {status}")
    if not args.check:
        with open(os.path.join(args.out, "manifest.txt"), "w") as f:
            f.write("\n".join(manifest) + "\n")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
