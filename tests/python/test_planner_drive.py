"""prix.Planner equals `prix plan`; prix.drive equals `prix drive`'s route files, with a spec, a
checkpoint and a Python callable as the agent; checkpoint agents score as `prix eval` scores them."""
import glob
import json
import math

import numpy as np
import pytest

import prix
from conftest import assert_row_equal, cli_eval, read_json, run_cli


def poses_of_plan_json(j):
    return np.array([[p["x"], p["y"], p["heading"]] for p in j["poses"]])


def test_planner_equals_cli(world, weights, work):
    src = prix.Source(world)
    t = src.tokens("test")[0]
    out = work / "plan.json"
    run_cli("plan", "--checkpoint", weights, "--data", world, "--scene", t, "--out", out, "--threads", 1)
    want = poses_of_plan_json(read_json(out))
    p = prix.Planner(weights, threads=1)
    assert p.model == "prix-tiny"
    s = src.scene(t)
    r = p.plan_scene(s)
    assert r["trajectory"].dtype == np.float32 and r["trajectory"].shape == (8, 3)
    assert r["modes"].shape[1:] == (8, 3) and r["scores"].shape == (r["modes"].shape[0],)
    np.testing.assert_array_equal(r["trajectory"].astype(np.float64), want.astype(np.float32).astype(np.float64))
    # the three views + status, the stitched image, the camera tensor: the same input, the same plan
    r2 = p.plan([c.image for c in s.cameras], s.status)
    np.testing.assert_array_equal(r2["trajectory"], r["trajectory"])
    w, h = p.image_size
    r3 = p.plan(s.stitched(w, h), list(map(float, s.status)))
    np.testing.assert_array_equal(r3["trajectory"], r["trajectory"])
    r4 = p.plan(s.camera_feature(w, h), s.status.astype(np.float64))
    np.testing.assert_array_equal(r4["trajectory"], r["trajectory"])
    # a batch of statuses -> a batch of plans (as `prix plan --status A B`)
    st = np.stack([s.status, s.status])
    st[1, 4] += 3.0
    rb = p.plan(s.camera_feature(w, h), st)
    assert rb["trajectory"].shape == (2, 8, 3) and rb["scores"].shape[0] == 2
    np.testing.assert_allclose(rb["trajectory"][0], r["trajectory"], atol=1e-5)


def test_planner_refuses_bad_input(world, weights, tmp_path):
    p = prix.Planner(weights, threads=1)
    s = prix.Source(world).scene(prix.Source(world).tokens("test")[0])
    imgs = [c.image for c in s.cameras]
    w, h = p.image_size
    for cam, st, msg in [
        (imgs, np.zeros(7, np.float32), r"status: must have shape \[8\]"),
        (imgs, np.full(8, np.nan, np.float32), "not finite"),
        (imgs, np.zeros((2, 3, 8), np.float32), "status: must have shape"),
        (imgs[:2], s.status, "three front views"),
        (np.zeros((3, 10, 10), np.float32), s.status, "camera: must have shape"),
        (np.zeros((3, h, w), np.float64), s.status, "camera: dtype must be float32"),
        (np.zeros((3, h, 2 * w), np.float32)[:, :, ::2], s.status, "not C-contiguous"),
        (np.zeros((2, 3, h, w), np.float32), np.zeros((3, 8), np.float32), "batch 2 for 3 status rows"),
        (np.zeros((h, w, 3), np.uint8)[:, :-1], s.status, "stitched uint8 image must be"),
    ]:
        with pytest.raises(prix.Error, match=msg):
            p.plan(cam, st)
    with pytest.raises(prix.Error, match="no such file"):
        prix.Planner(str(tmp_path / "missing.safetensors"))
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 64)
    with pytest.raises(prix.Error):
        prix.Planner(str(tmp_path / "junk.safetensors"))
    with pytest.raises(prix.Error, match="denoising_steps"):
        prix.Planner(weights, denoising_steps=0)


def test_checkpoint_agent_scores_as_cli(world, weights, work):
    want = cli_eval(work / "eval-ckpt", "--data", world, "--split", "test", "--agent", "checkpoint:" + weights, "--threads", 1)
    ev = prix.evaluate(world, split="test", agent="checkpoint:" + weights)
    cols = prix.Scorer("pdms").columns
    for r in ev["rows"]:
        assert_row_equal(r, want[r["token"]], cols, r["token"])


def route_without_extras(r):
    return {k: v for k, v in r.items() if k not in ("agent", "cls", "driving_score")}


def test_drive_equals_cli(world, weights, work):
    src = prix.Source(world)
    t = src.tokens("test")[0]
    out = work / "drive"
    run_cli("drive", "--data", world, "--split", "test", "--agent", "constant-velocity", "--out", out, "--duration-s", 4,
            "--no-progress", "--scenes", 1)
    want = read_json(glob.glob(str(out / "routes" / "*" / f"{t}.json"))[0])
    r = prix.drive(world, t, "constant-velocity", duration_s=4)
    assert route_without_extras(r) == want
    assert 0 <= r["cls"] <= 100 and 0 <= r["driving_score"] <= 100

    # A Python callable with the same rule drives the same route.
    def cv(scene):
        e = scene.ego[scene.current_index]
        v = math.hypot(e[3], e[4])
        return np.array([[(k + 1) * 0.5 * v, 0.0, 0.0] for k in range(8)])

    cv.inputs = "privileged"
    r2 = prix.drive(world, t, cv, duration_s=4)
    assert route_without_extras(r2) == want
    assert r2["agent"] == "python cv"

    # An object with .plan that reads the cameras (sensor agent: images rendered for it).
    class Sensing:
        name = "sensing"
        seen = []

        def plan(self, scene):
            self.seen.append(scene.images["cam_f0"].shape)
            return cv(scene)

    a = Sensing()
    r3 = prix.drive(world, t, a, duration_s=4)
    assert route_without_extras(r3) == want and len(a.seen) == len(want["plans"]) and a.seen[0][2] == 3

    # A checkpoint agent drives as `prix drive --agent checkpoint:W`.
    out2 = work / "drive-ckpt"
    run_cli("drive", "--data", world, "--split", "test", "--agent", "checkpoint:" + weights, "--out", out2, "--duration-s", 2,
            "--no-progress", "--scenes", 1)
    want2 = read_json(glob.glob(str(out2 / "routes" / "*" / f"{t}.json"))[0])
    assert route_without_extras(prix.drive(world, t, "checkpoint:" + weights, duration_s=2)) == want2

    # Several tokens -> one result each.
    rs = prix.drive(world, src.tokens("test")[:2], "expert", duration_s=1)
    assert [x["token"] for x in rs] == src.tokens("test")[:2]


def test_drive_agent_failures(world):
    t = prix.Source(world).tokens("test")[0]

    def boom(scene):
        raise KeyError("boom")

    with pytest.raises(KeyError, match="boom"):  # the callable's own exception comes back
        prix.drive(world, t, boom, duration_s=1)
    r = prix.drive(world, t, lambda s: np.zeros((7, 3)), duration_s=1)  # a bad plan fails the route, as in prix drive
    assert r["failed"] and "7 poses" in r["failure"] and r["cls"] == 0
    r = prix.drive(world, t, lambda s: np.full((8, 3), np.nan), duration_s=1)
    assert r["failed"] and "not finite" in r["failure"]
    with pytest.raises(prix.Error, match="duration"):
        prix.drive(world, t, "expert", duration_s=0)
    with pytest.raises(prix.Error, match="agent inputs"):
        prix.drive(world, t, boom, inputs="lidar")
    with pytest.raises(prix.Error, match="agent must be"):
        prix.drive(world, t, 42)


def test_python_agent_in_evaluate(world, work):
    want = cli_eval(work / "eval-cv", "--data", world, "--split", "test", "--agent", "constant-velocity")

    def cv(scene):
        e = scene.ego[scene.current_index]
        v = math.hypot(e[3], e[4])
        return [[(k + 1) * 0.5 * v, 0.0, 0.0] for k in range(8)]

    for inputs in ("sensors", "privileged"):
        ev = prix.evaluate(world, split="test", agent=cv, inputs=inputs, threads=2)
        for r in ev["rows"]:
            assert_row_equal(r, want[r["token"]], prix.Scorer("pdms").columns, r["token"])

    def boom(scene):
        raise ValueError("no plan today")

    with pytest.raises(ValueError, match="no plan today"):
        prix.evaluate(world, split="test", agent=boom, inputs="privileged")
    with pytest.raises(ValueError, match="no plan today"):
        prix.evaluate(world, split="test", agent=boom)
    assert json.dumps(want)
