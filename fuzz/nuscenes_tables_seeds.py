#!/usr/bin/env python3
"""Writes the seeds of fuzz_nuscenes_tables (fuzz/corpus/nuscenes_tables/) and the review inputs
replayed by tests/scene/test_nuscenes_fuzz_regressions.cpp (tests/fixtures/fuzz/nuscenes_tables/)
from the fixture tests/fixtures/nuscenes-mini/v1.0-mini. An input is one byte (which table,
index into TABLES, the order of fuzz/fuzz_nuscenes_tables.cpp) and that table's JSON text; a seed
is a fixture table as compact JSON. Standard library only.

  python3 fuzz/nuscenes_tables_seeds.py
"""
import copy
import json
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = ["sensor", "calibrated_sensor", "sample_data", "ego_pose", "log", "category",
          "instance", "visibility", "scene", "sample", "sample_annotation"]
FIXTURE = os.path.join(ROOT, "tests", "fixtures", "nuscenes-mini", "v1.0-mini")


def table(name):
    with open(os.path.join(FIXTURE, name + ".json")) as f:
        return json.load(f)


def write(path, name, records):
    with open(path, "wb") as f:
        f.write(bytes([TABLES.index(name)]) + json.dumps(records, separators=(",", ":")).encode())


def main():
    seeds = os.path.join(ROOT, "fuzz", "corpus", "nuscenes_tables")
    review = os.path.join(ROOT, "tests", "fixtures", "fuzz", "nuscenes_tables")
    os.makedirs(seeds, exist_ok=True)
    os.makedirs(review, exist_ok=True)
    for name in TABLES:
        write(os.path.join(seeds, name + ".seed"), name, table(name))

    # Found by review while writing the target (each fails at open with the error
    # tests/scene/test_nuscenes_fuzz_regressions.cpp expects):
    # a float timestamp beyond int64 (nlohmann's get<int64_t> casts it: UB) ...
    s = table("sample")
    s[1]["timestamp"] = 1e30
    write(os.path.join(review, "review-timestamp_float"), "sample", s)
    # ... an int64 timestamp whose difference to the next keyframe overflows (UB in load) ...
    s = table("sample")
    s[0]["timestamp"] = -(2 ** 63)
    write(os.path.join(review, "review-timestamp_min"), "sample", s)
    # ... a width beyond int (UB in the cast to int) ...
    d = table("sample_data")
    key = next(i for i, r in enumerate(d) if r["is_key_frame"])
    d[key]["width"] = 1e30
    write(os.path.join(review, "review-width_float"), "sample_data", d)
    # ... a sample of a scene that its sample.next chain never reaches: has() accepted its token
    # and load() threw std::out_of_range from its empty channel map ...
    s = table("sample")
    extra = copy.deepcopy(s[0])
    extra["token"] = "0ff0c4a1n0ff0c4a1n0ff0c4a1n00000"
    extra["prev"] = extra["next"] = ""
    s.append(extra)
    write(os.path.join(review, "review-sample_off_chain"), "sample", s)
    # ... and a token listed twice (the first record was silently replaced in the index).
    s = table("sample")
    s.append(copy.deepcopy(s[2]))
    write(os.path.join(review, "review-duplicate_sample"), "sample", s)
    a = table("sample_annotation")
    a.append(copy.deepcopy(a[5]))
    write(os.path.join(review, "review-duplicate_annotation"), "sample_annotation", a)


if __name__ == "__main__":
    main()
