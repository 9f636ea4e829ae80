"""Bad input from Python is one prix.Error with the CLI's kind of one-line message, never a crash;
the module survives being called from several Python threads at once; `import prix` stays light."""
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

import prix
from conftest import BUILD_DIR, GOLDEN


@pytest.fixture(scope="module")
def scene(world):
    src = prix.Source(world)
    return src.scene(src.tokens("test")[0], images=False)


BAD_TRAJECTORIES = [
    (np.zeros((7, 3)), "7 poses, expected 8"),
    (np.zeros((8, 2)), r"shape \[N, 3\]"),
    (np.zeros((2, 8, 3)), r"shape \[N, 3\]"),
    (np.zeros((0, 3)), r"shape \[N, 3\]"),
    (np.zeros((8, 3), np.int64), "dtype must be float32 or float64"),
    (np.zeros((8, 3), np.complex128), "dtype must be float32 or float64"),
    (np.zeros((8, 6))[:, ::2], "not C-contiguous"),
    (np.asfortranarray(np.zeros((8, 3))), "not C-contiguous"),
    (np.full((8, 3), np.nan), "pose 0 is not finite"),
    (np.array([[0, 0, 0]] * 7 + [[np.inf, 0, 0]], dtype=np.float32), "pose 7 is not finite"),
    ("abc", "not an array of numbers"),
    (None, "got None"),
    ([[1, 2, 3], [4, 5]], "not an array of numbers"),
    (np.zeros((8, 3), dtype=object), "dtype"),
]


@pytest.mark.parametrize("bad,message", BAD_TRAJECTORIES)
def test_bad_trajectory_is_one_error(scene, bad, message):
    with pytest.raises(prix.Error, match=message):
        prix.Scorer("pdms").score(scene, bad)


def test_bad_batches(scene):
    sc = prix.Scorer("pdms")
    with pytest.raises(prix.Error, match=r"trajectories\[1\]: pose 2 is not finite"):
        t = np.zeros((3, 8, 3))
        t[1, 2, 0] = np.nan
        sc.score_many(scene, t)
    with pytest.raises(prix.Error, match=r"trajectories\[1\].*7 poses"):
        sc.score_many(scene, [np.zeros((8, 3)), np.zeros((7, 3))])
    with pytest.raises(prix.Error, match="2 scenes for 3 trajectories"):
        sc.score_many([scene, scene], np.zeros((3, 8, 3)))
    with pytest.raises(prix.Error, match="no trajectories"):
        sc.score_many(scene, [])
    with pytest.raises(prix.Error, match="expected a prix.Scene"):
        sc.score_many([scene, "x"], np.zeros((2, 8, 3)))
    with pytest.raises(prix.Error, match="expected a prix.Scene"):
        sc.score("not a scene", np.zeros((8, 3)))
    with pytest.raises(prix.Error, match="not C-contiguous"):
        sc.score_many(scene, np.zeros((4, 8, 6))[:, :, ::2])


def test_bad_arguments():
    with pytest.raises(prix.Error, match="unknown metric 'pdm'"):
        prix.Scorer("pdm")
    with pytest.raises(prix.Error, match="traffic reactive needs metric epdms"):
        prix.Scorer("pdms", traffic="reactive")
    with pytest.raises(prix.Error, match="unknown traffic"):
        prix.Scorer("epdms", traffic="idm")
    with pytest.raises(prix.Error, match="threads"):
        prix.Scorer("pdms", threads=100000)
    with pytest.raises(prix.Error, match="threads"):
        prix.Scorer("pdms", threads=-1)
    with pytest.raises(prix.Error, match="exactly one of data"):
        prix.evaluate()
    with pytest.raises(prix.Error, match="no such file or folder"):
        prix.read_cases("/no/such/cases")
    with pytest.raises(prix.Error):
        prix.read_cases(os.path.join(GOLDEN, "README.md"))


def test_missing_files_and_unknown_tokens(world, tmp_path):
    with pytest.raises(prix.Error, match="no such dataset folder"):
        prix.Source(str(tmp_path / "nothing"))
    with pytest.raises(prix.Error):
        prix.Source("bogus:/x")
    src = prix.Source(world)
    with pytest.raises(prix.Error, match="has no scene 'nope'"):
        src.scene("nope")
    with pytest.raises(prix.Error, match=r"has no scene '\.\./\.\./etc/passwd'"):
        src.scene("../../etc/passwd")
    with pytest.raises(prix.Error):
        src.tokens("no-such-split")
    with pytest.raises(prix.Error, match="no trajectory for scene"):
        r = prix.evaluate(world, split="test", trajectories={"x": np.zeros((8, 3))})
        raise prix.Error(r["rows"][0]["error"])  # invalid rows say why
    with pytest.raises(prix.Error, match="unknown agent"):
        prix.evaluate(world, split="test", agent="no-such-agent")
    with pytest.raises(prix.Error, match="has no scene 'nope'"):
        prix.drive(world, "nope", "expert", duration_s=1)
    with pytest.raises(prix.Error, match="needs a synthetic world"):
        prix.drive("nuscenes:/x", "t", "expert")
    with pytest.raises(prix.Error):
        prix.write_submission(str(tmp_path), {"t": np.zeros((8, 3))})  # a folder


def test_bad_submissions(tmp_path):
    with pytest.raises(prix.Error, match="8"):
        prix.submission_pickle({"t": np.zeros((7, 3))})
    with pytest.raises(prix.Error, match="not finite"):
        prix.submission_pickle({"t": np.full((8, 3), np.nan)})
    with pytest.raises(prix.Error, match="empty token"):
        prix.submission_pickle({"": np.zeros((8, 3))})
    with pytest.raises(prix.Error, match="navsim-v1"):
        prix.submission_pickle({"t": np.zeros((8, 3))}, format="navsim-v3")
    with pytest.raises(prix.Error):
        prix.submission_pickle({"t": np.zeros((8, 3))}, second_stage={"u": np.zeros((8, 3))}, format="navsim-v1")
    with pytest.raises(prix.Error, match="keys must be scene tokens"):
        prix.submission_pickle({1: np.zeros((8, 3))})


def test_scene_features_refuse_bad_sizes(scene):
    with pytest.raises(prix.Error, match="out of range"):
        scene.stitched(0, 10)
    with pytest.raises(prix.Error, match="three front views"):
        prix.stitch([np.zeros((90, 160, 3), np.uint8)] * 2)
    with pytest.raises(prix.Error, match="16:9"):
        prix.stitch([np.zeros((100, 100, 3), np.uint8)] * 3)
    with pytest.raises(prix.Error, match="dtype must be uint8"):
        prix.stitch([np.zeros((90, 160, 3), np.float32)] * 3)
    with pytest.raises(prix.Error, match="same size"):
        prix.stitch([np.zeros((90, 160, 3), np.uint8), np.zeros((180, 320, 3), np.uint8), np.zeros((90, 160, 3), np.uint8)])


def test_many_python_threads(world):
    """Sources, scenes, score and score_many from 8 Python threads at once give the sequential numbers."""
    src = prix.Source(world)
    tokens = src.tokens("test") + src.tokens("val")
    scorers = {m: prix.Scorer(m, threads=2) for m in ("pdms", "epdms")}
    shared = {t: src.scene(t, images=False) for t in tokens}  # one Scene object per token, shared by all threads
    rng = np.random.default_rng(1)
    noise = rng.normal(0, 0.2, size=(16, 8, 3)) * np.array([1.0, 1.0, 0.02])
    want = {(m, t): scorers[m].score_many(shared[t], shared[t].future_trajectory()[None] + noise)[("PDMS" if m == "pdms" else "EPDMS")]
            for m in scorers for t in tokens}
    errors = []

    def worker(k):
        try:
            for i in range(6):
                t = tokens[(k + i) % len(tokens)]
                m = ("pdms", "epdms")[(k + i) % 2]
                key = "PDMS" if m == "pdms" else "EPDMS"
                own = src.scene(t, images=(i % 3 == 0))  # a fresh Scene: its own scorer cache
                for s in (shared[t], own):
                    got = scorers[m].score_many(s, s.future_trajectory()[None] + noise)[key]
                    np.testing.assert_array_equal(got, want[(m, t)])
                    one = scorers[m].score(s, s.future_trajectory() + noise[3])[key]
                    assert one == want[(m, t)][3]
                with pytest.raises(prix.Error):
                    scorers[m].score(own, np.zeros((5, 3)))
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors


def test_gil_is_released_while_scoring(world):
    """A Python thread keeps running while score_many works (the GIL is released)."""
    src = prix.Source(world)
    s = src.scene(src.tokens("test")[0], images=False)
    trajs = np.repeat(s.future_trajectory()[None], 400, axis=0)
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    prix.Scorer("epdms", threads=1).score_many(s, trajs)
    stop.set()
    th.join()
    assert len(ticks) > 5


def test_import_does_not_load_libtorch(world):
    code = ("import prix; s = prix.Source(%r); sc = prix.Scorer('pdms'); t = s.tokens('test')[0];"
            "x = s.scene(t); sc.score(x, x.future_trajectory());"
            "maps = open('/proc/self/maps').read(); print('libtorch' in maps or 'libc10' in maps)") % world
    env = dict(os.environ, PYTHONPATH=os.path.join(BUILD_DIR, "python"))
    r = subprocess.run([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True, check=True)
    assert r.stdout.strip() == "False"
