#!/usr/bin/python3
"""Scales the NAVSIM test fixture up for speed figures (docs/benchmarks.md, "NAVSIM data").

Copies the fixture's log pickles N times under new log names with every token rewritten (so
each copy is a distinct log of distinct scenes); images and maps are shared with the fixture
through symlinks. Run with Debian's python3 (NumPy):

  bench/navsim_scale.py --fixture build/fixtures/navsim --copies 50 --out /tmp/navsim-x50
"""
import argparse
import os
import pickle


def retoken(tok, i):
    return "%016x" % (int(tok, 16) ^ (i * 0x9E3779B97F4A7C15 % (1 << 64)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixture", required=True)
    ap.add_argument("--copies", type=int, default=50)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    logs = os.path.join(a.fixture, "navsim_logs", "mini")
    out_logs = os.path.join(a.out, "navsim_logs", "mini")
    os.makedirs(out_logs, exist_ok=True)
    for name in ("sensor_blobs", "maps"):
        dst = os.path.join(a.out, name)
        if not os.path.exists(dst):
            os.symlink(os.path.abspath(os.path.join(a.fixture, name)), dst)
    for fn in sorted(os.listdir(logs)):
        frames = pickle.load(open(os.path.join(logs, fn), "rb"))
        for i in range(a.copies):
            log = frames[0]["log_name"] + "-c%03d" % i
            copy = []
            for f in frames:
                g = dict(f)
                g["log_name"] = log
                for k in ("token", "sample_prev", "sample_next"):
                    if g[k] is not None:
                        g[k] = retoken(g[k], i + 1)
                copy.append(g)
            with open(os.path.join(out_logs, log + ".pkl"), "wb") as fh:
                pickle.dump(copy, fh, protocol=4)
    print("wrote %d logs to %s" % (len(os.listdir(out_logs)), out_logs))


if __name__ == "__main__":
    main()
