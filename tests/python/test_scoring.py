"""Every number from Python equals the CLI's for the same input: golden NAVSIM v1.1 / v2.2 cases,
a world split, the NAVSIM fixture (PDMS and EPDMS with one-stage EC), the nuScenes fixture."""
import json
import math
import os

import numpy as np
import pytest

import prix
from conftest import GOLDEN, NUSCENES, assert_row_equal, cell, cli_eval, read_json, run_cli


def constant_velocity(scene):
    e = scene.ego[scene.current_index]
    v = math.hypot(e[3], e[4])
    return np.array([[(k + 1) * 0.5 * v, 0.0, 0.0] for k in range(8)])


@pytest.mark.parametrize("version,metric", [("v1.1", "pdms"), ("v2.2", "epdms")])
def test_golden_cases_equal_cli(work, version, metric):
    cases_dir = os.path.join(GOLDEN, f"navsim-{version}")
    want = cli_eval(work / f"golden-{version}", "--cases", cases_dir, "--metric", metric)
    cases = prix.read_cases(cases_dir)
    assert len(cases) == len(want) > 0
    scorer = prix.Scorer(metric)
    for c in cases:
        assert c.trajectory is not None and c.trajectory.shape[1] == 3
        assert_row_equal(scorer.score(c, c.trajectory), want[c.token], scorer.columns, c.scenario)
    # The same through evaluate (prix eval in-process) and score_many (one scene per trajectory).
    ev = prix.evaluate(scenes=cases, metric=metric)
    for r in ev["rows"]:
        assert r["valid"], r
        assert_row_equal(r, want[r["token"]], scorer.columns, r["name"])
    many = scorer.score_many(cases, [c.trajectory for c in cases])
    for i, c in enumerate(cases):
        assert_row_equal({k: float(v[i]) for k, v in many.items()}, want[c.token], scorer.columns, c.scenario)
    summary = read_json(work / f"golden-{version}" / "summary.json")
    assert cell(ev["summary"]["score"]) == cell(summary["score"])
    for k, v in summary["metrics"].items():
        assert cell(ev["summary"]["metrics"][k]) == cell(v), k


@pytest.mark.parametrize("metric", ["pdms", "epdms"])
def test_world_split_equal_cli(world, work, metric):
    want = cli_eval(work / f"world-{metric}", "--data", world, "--split", "test", "--agent", "expert", "--metric", metric)
    src = prix.Source(world)
    tokens = src.tokens("test")
    assert len(tokens) == len(want) > 0
    scorer = prix.Scorer(metric)
    ev = prix.evaluate(world, split="test", agent="expert", metric=metric, threads=2)
    assert [r["token"] for r in ev["rows"]] == tokens
    for r in ev["rows"]:
        assert_row_equal(r, want[r["token"]], scorer.columns, r["token"])
    # One scene at a time: every column (EPDMS: EC pairs scenes of one log, which a single
    # scene cannot see; a world's scenes are of different logs, so EC is n/a either way).
    for t in tokens:
        s = src.scene(t, images=False)
        assert_row_equal(scorer.score(s, s.future_trajectory()), want[t], scorer.columns, t)


@pytest.mark.parametrize("metric", ["pdms", "epdms"])
def test_navsim_fixture_equal_cli(navsim_spec, work, metric):
    want = cli_eval(work / f"navsim-{metric}", "--data", navsim_spec, "--split", "all_interval1", "--agent",
                    "constant-velocity", "--metric", metric)
    scorer = prix.Scorer(metric)
    ev = prix.evaluate(navsim_spec, split="all_interval1", agent="constant-velocity", metric=metric)
    assert len(ev["rows"]) == len(want) > 10
    for r in ev["rows"]:
        assert_row_equal(r, want[r["token"]], scorer.columns, r["token"])
    if metric == "epdms":  # consecutive frames of a log: EC defined for all but each log's first scene
        assert sum(1 for r in ev["rows"] if not math.isnan(r["EC"])) > 0
    # The same trajectories computed in Python and given as {token: array}.
    src = prix.Source(navsim_spec)
    scenes = {t: src.scene(t, images=False) for t in src.tokens("all_interval1")}
    trajs = {t: constant_velocity(s) for t, s in scenes.items()}
    ev2 = prix.evaluate(navsim_spec, split="all_interval1", trajectories=trajs, metric=metric)
    for r in ev2["rows"]:
        assert_row_equal(r, want[r["token"]], scorer.columns, r["token"])
    # Scene by scene: all columns but EC and the EPDMS that includes it.
    cols = [c for c in scorer.columns if metric == "pdms" or c not in ("EC", "EPDMS")]
    for t, s in scenes.items():
        assert_row_equal(scorer.score(s, trajs[t]), want[t], cols, t)


def test_two_stage_world_equal_cli(work):
    d = work / "two-stage"
    d.mkdir()
    (d / "world.yaml").write_text("camera:\n  width: 192\n  height: 108\n  render: false\nsplits:\n  test_fraction: 0.5\n")
    run_cli("world", "generate", "--config", d / "world.yaml", "--scenes", 6, "--seed", 3, "--out", d / "w", "--two-stage",
            "--no-progress")
    want = cli_eval(d / "eval", "--data", d / "w", "--metric", "epdms", "--two-stage", "--agent", "expert")
    ev = prix.evaluate(str(d / "w"), split="test", agent="expert", metric="epdms", two_stage=True)
    assert len(ev["rows"]) == len(want) > 6
    for r in ev["rows"]:
        assert_row_equal(r, want[r["token"]], prix.Scorer("epdms").columns, r["token"])
    summary = read_json(d / "eval" / "summary.json")
    assert "%.6f" % ev["two_stage"]["epdms"] == summary["two_stage_epdms"]
    with pytest.raises(prix.Error, match="metric epdms"):
        prix.evaluate(str(d / "w"), split="test", agent="expert", two_stage=True)


def test_nuscenes_fixture_equal_cli(work):
    out = work / "nusc-cli"
    cli_rows = cli_eval(out, "--data", NUSCENES, "--split", "mini_train", "--metric", "nuscenes", "--agent", "constant-velocity")
    ev = prix.evaluate(NUSCENES, split="mini_train", agent="constant-velocity", metric="nuscenes")
    want = read_json(out / "summary.json")
    assert ev["summary"] == want
    assert [r["token"] for r in ev["rows"]] == list(cli_rows)
    assert sum(r["evaluated"] for r in ev["rows"]) > 0
    for r in ev["rows"]:
        for k, v in cli_rows[r["token"]].items():
            if k not in ("case", "evaluated"):
                assert cell(r[k]) == cell(float(v)) if v else math.isnan(r[k]), (r["token"], k)
    # The same plans given as trajectories (constant velocity at the rear axle).
    src = prix.Source(NUSCENES)
    trajs = {t: constant_velocity(src.scene(t, images=False)) for t in src.tokens("mini_train")}
    ev2 = prix.evaluate(NUSCENES, split="mini_train", trajectories=trajs, metric="nuscenes")
    assert ev2["summary"]["aggregate"] == want["aggregate"]


def test_evaluate_writes_the_report_files(world, work):
    out = work / "py-report"
    prix.evaluate(world, split="test", agent="expert", metric="pdms", out=str(out))
    want = cli_eval(work / "world-pdms-2", "--data", world, "--split", "test", "--agent", "expert")
    with open(out / "scenes.csv") as f, open(work / "world-pdms-2" / "scenes.csv") as g:
        assert f.read() == g.read()
    assert json.load(open(out / "summary.json"))["score"] == json.load(open(work / "world-pdms-2" / "summary.json"))["score"]
    assert want


def test_score_many_equals_score(world):
    src = prix.Source(world)
    s = src.scene(src.tokens("test")[0], images=False)
    base = s.future_trajectory()
    rng = np.random.default_rng(0)
    trajs = base[None] + rng.normal(0, 0.3, size=(64, 8, 3)) * np.array([1.0, 1.0, 0.05])
    for metric in ("pdms", "epdms"):
        scorer = prix.Scorer(metric, threads=2)
        many = scorer.score_many(s, trajs)
        assert set(many) == set(scorer.columns)
        for k, v in many.items():
            assert v.dtype == np.float64 and v.shape == (64,)
        for i in range(0, 64, 7):
            one = scorer.score(s, trajs[i])
            for c in scorer.columns:
                assert cell(one[c]) == cell(float(many[c][i])), (metric, i, c)
        # float32 input gives the numbers of its float64 copy
        m32 = scorer.score_many(s, trajs.astype(np.float32))
        m64 = scorer.score_many(s, trajs.astype(np.float32).astype(np.float64))
        for c in scorer.columns:
            np.testing.assert_array_equal(m32[c], m64[c])
    # Across scenes: one trajectory per scene.
    scenes = [src.scene(t, images=False) for t in src.tokens("test")]
    scorer = prix.Scorer("pdms")
    many = scorer.score_many(scenes, [x.future_trajectory() for x in scenes])
    for i, x in enumerate(scenes):
        assert cell(float(many["PDMS"][i])) == cell(scorer.score(x, x.future_trajectory())["PDMS"])


def test_reactive_traffic_matches_cli(world, work):
    want = cli_eval(work / "world-reactive", "--data", world, "--split", "test", "--agent", "expert", "--metric", "epdms",
                    "--traffic", "reactive")
    scorer = prix.Scorer("epdms", traffic="reactive")
    src = prix.Source(world)
    for t in src.tokens("test"):
        s = src.scene(t, images=False)
        assert_row_equal(scorer.score(s, s.future_trajectory()), want[t], scorer.columns, t)


def test_evaluate_takes_a_source_object(navsim_spec):
    src = prix.Source(navsim_spec)
    a = prix.evaluate(src, split="all_interval1", agent="expert", metric="epdms")
    b = prix.evaluate(navsim_spec, split="all_interval1", agent="expert", metric="epdms")
    assert [cell(r["EPDMS"]) for r in a["rows"]] == [cell(r["EPDMS"]) for r in b["rows"]]
    n = prix.evaluate(prix.Source(NUSCENES), split="mini_train", agent="expert", metric="nuscenes")
    assert n["summary"]["keyframes"] > 0
