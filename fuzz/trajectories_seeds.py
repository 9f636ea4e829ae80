#!/usr/bin/env python3
"""Writes the seeds of fuzz_trajectories (fuzz/corpus/trajectories/): small trajectories files in
the formats `prix eval --agent FILE` reads (src/eval/runner.cpp, parse_trajectories), each with
8 poses (4 s at 0.5 s) of gentle driving so that the scored path runs too. Standard library only.

  python3 fuzz/trajectories_seeds.py [OUT_DIR]
"""
import json
import math
import os
import struct
import sys


def poses(v, yaw_rate=0.0, n=8, dt=0.5):
    out, x, y, h = [], 0.0, 0.0, 0.0
    for _ in range(n):
        h += yaw_rate * dt
        x += v * dt * math.cos(h)
        y += v * dt * math.sin(h)
        out.append([round(x, 6), round(y, 6), round(h, 6)])
    return out


def safetensors(tensors, metadata=None):
    """tensors: [(name, dtype 'F32' | 'F64', rows)] -> safetensors bytes (little-endian)."""
    header, data = {}, b""
    if metadata:
        header["__metadata__"] = metadata
    for name, dtype, rows in tensors:
        fmt = "<%d%s" % (3 * len(rows), "f" if dtype == "F32" else "d")
        b = struct.pack(fmt, *[c for r in rows for c in r])
        header[name] = {"dtype": dtype, "shape": [len(rows), 3], "data_offsets": [len(data), len(data) + len(b)]}
        data += b
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    return struct.pack("<Q", len(h)) + h + data


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "corpus", "trajectories")
    os.makedirs(out, exist_ok=True)
    seeds = {
        "plain.json": json.dumps({"a1b2c3d4e5f60718": poses(8.0), "f0e1d2c3b4a59687": poses(5.0, 0.15)}),
        "wrapped_poses.json": json.dumps({"trajectories": {"0123456789abcdef": {"poses": poses(3.0, -0.1)},
                                                           "fedcba9876543210": poses(0.0)}}),
        "f32.safetensors": safetensors([("a1b2c3d4e5f60718", "F32", poses(8.0)), ("f0e1d2c3b4a59687", "F32", poses(6.0, 0.2))]),
        "f64_meta.safetensors": safetensors([("0123456789abcdef", "F64", poses(4.0, 0.05)), ("short", "F64", poses(2.0, n=6))],
                                            {"format": "pt", "agent": "constant-velocity"}),
    }
    for name, body in seeds.items():
        with open(os.path.join(out, name), "wb") as f:
            f.write(body.encode() if isinstance(body, str) else body)


if __name__ == "__main__":
    main()
