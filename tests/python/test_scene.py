"""A scene read in Python equals the scene JSON the CLI writes (world generate, convert navsim,
convert nuscenes); arrays keep their dtypes and shapes; views are zero-copy and read-only."""
import json
import math
import os

import numpy as np
import pytest

import prix
from conftest import NUSCENES, SOURCE_DIR, run_cli


def without_image_paths(j):
    for c in j.get("cameras", []):
        c.pop("image_path", None)
    return j


def check_arrays_against_json(s, j):
    ego = s.ego
    assert ego.dtype == np.float64 and ego.shape == (len(j["ego"]), 7)
    assert s.ego_time_us.dtype == np.int64 and s.ego_time_us.shape == (len(j["ego"]),)
    assert not ego.flags.writeable and not ego.flags.owndata
    assert s.current_index == j["current_index"]
    assert s.token == j["token"]
    assert s.history.shape == (s.current_index + 1, 3) and s.history.dtype == np.float64
    np.testing.assert_allclose(s.history[-1], 0, atol=1e-12)
    assert s.status.dtype == np.float32 and s.status.shape == (8,)
    assert s.status[s.command] == 1.0 and s.status[:4].sum() == 1.0
    assert s.route.dtype == np.float64 and s.route.ndim == 2 and s.route.shape[1] == 2
    a = s.agents()
    n = len(a["token"])
    assert a["box"].shape == (n, 5) and a["velocity"].shape == (n, 2) and a["height"].shape == (n,)
    assert s.agent_times.dtype == np.float64


def test_world_scene_equals_its_json(world):
    src = prix.Source(world)
    assert src.splits() == ["test", "train", "val"]
    for t in src.tokens("test"):
        s = src.scene(t)
        with open(os.path.join(world, "scenes", t, "scene.json")) as f:
            want = json.load(f)
        got = json.loads(s.to_json())
        assert without_image_paths(got) == without_image_paths(json.loads(json.dumps(want)))
        check_arrays_against_json(s, want)
        # ego view against the JSON values
        for i, e in enumerate(want["ego"]):
            row = s.ego[i]
            assert list(row) == e["pose"] + e["v"] + e["a"], (t, i)
            assert s.ego_time_us[i] == e["time_us"]
        # camera images: HxWx3 uint8 views; the stitched input and the model input agree
        for cam in s.cameras:
            assert cam.image.dtype == np.uint8 and cam.image.shape == (cam.height, cam.width, 3)
            assert not cam.image.flags.writeable and not cam.image.flags.owndata
            assert cam.intrinsics.shape == (3, 3) and cam.rotation.shape == (3, 3) and cam.translation.shape == (3,)
        st = s.stitched(512, 128)
        feat = s.camera_feature(512, 128)
        assert st.dtype == np.uint8 and st.shape == (128, 512, 3)
        assert feat.dtype == np.float32 and feat.shape == (3, 128, 512)
        np.testing.assert_array_equal(feat, st.transpose(2, 0, 1).astype(np.float32) / np.float32(255))
        np.testing.assert_array_equal(prix.stitch([c.image for c in s.cameras], 512, 128), st)
        # a scene loaded without images has none; everything else is the same
        bare = src.scene(t, images=False)
        assert all(c.image is None for c in bare.cameras)
        assert bare.to_json() == s.to_json()
        # round trip
        assert prix.Scene.from_json(s.to_json()).to_json() == s.to_json()


def test_views_keep_the_scene_alive(world):
    src = prix.Source(world)
    t = src.tokens("test")[0]
    ego = src.scene(t).ego  # the Scene object is gone; its view is the only reference
    img = src.scene(t).cameras[1].image
    want = src.scene(t)
    np.testing.assert_array_equal(ego, want.ego)
    np.testing.assert_array_equal(img, want.cameras[1].image)
    with pytest.raises(ValueError):
        ego[0, 0] = 1.0


def test_navsim_scene_equals_converted_json(navsim_dir, navsim_spec, work):
    out = work / "navsim-converted"
    run_cli("convert", "navsim", "--logs", f"{navsim_dir}/navsim_logs/mini", "--blobs", f"{navsim_dir}/sensor_blobs/mini",
            "--maps", f"{navsim_dir}/maps", "--filter", f"{navsim_dir}/filters/all_interval1.yaml", "--out", out,
            "--no-progress")
    src = prix.Source(navsim_spec)
    conv = prix.Source(str(out))
    tokens = src.tokens("all_interval1")
    assert conv.tokens("all_interval1") == tokens
    for t in tokens[:6]:
        s = src.scene(t, images=False)
        with open(out / "scenes" / t / "scene.json") as f:
            want = json.load(f)
        assert without_image_paths(json.loads(s.to_json())) == without_image_paths(want), t
        check_arrays_against_json(s, want)
    s = src.scene(tokens[0])
    f0 = s.images["cam_f0"]
    assert f0.shape == (1080, 1920, 3) and f0.dtype == np.uint8


def test_nuscenes_scene_equals_converted_json(work):
    out = work / "nusc-converted"
    root = os.path.join(SOURCE_DIR, "tests", "fixtures", "nuscenes-mini")
    run_cli("convert", "nuscenes", "--root", root, "--version", "v1.0-mini", "--out", out, "--no-progress", "--no-images")
    src = prix.Source(NUSCENES)
    for t in src.tokens("mini_train")[:4]:
        s = src.scene(t, images=False)
        with open(out / "scenes" / t / "scene.json") as f:
            want = json.load(f)
        assert without_image_paths(json.loads(s.to_json())) == without_image_paths(want), t
        assert s.ego.dtype == np.float64 and s.status.shape == (8,)
    s = src.scene(src.tokens("mini_train")[0])
    assert len(s.cameras) == 6 and all(c.image is not None and c.image.dtype == np.uint8 for c in s.cameras)


def test_golden_case_fields():
    cases = prix.read_cases(os.path.join(SOURCE_DIR, "tests", "fixtures", "golden", "navsim-v1.1"))
    c = cases[0]
    assert c.trajectory.dtype == np.float64 and c.trajectory.shape == (8, 3)
    assert not c.trajectory.flags.writeable
    assert isinstance(c.traffic_lights, dict)
    lanes = c.lanes()
    assert lanes and lanes[0]["centerline"].shape[1] == 2
    assert math.isfinite(c.trajectory_interval_s)
