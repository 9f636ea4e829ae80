"""prix.navsim against stand-in classes with NAVSIM's names and fields (NAVSIM itself cannot be
installed here): {token: Trajectory} scoring and a NAVSIM agent's AgentInput give the CLI's
numbers; the submission pickle is the one `prix eval --submission` writes and loads back."""
import io
import json
import math
import pickle

import numpy as np
import pytest

import prix
import prix.navsim as pn
from conftest import assert_row_equal, cli_eval


class StandInUnpickler(pickle.Unpickler):
    """Loads a submission as the NAVSIM server would, with this module's stand-ins for navsim / nuplan."""

    def find_class(self, module, name):
        if (module, name) == ("navsim.common.dataclasses", "Trajectory"):
            return pn.Trajectory
        if (module, name) == ("nuplan.planning.simulation.trajectory.trajectory_sampling", "TrajectorySampling"):
            return pn.TrajectorySampling
        return super().find_class(module, name)


class ConstantVelocityAgent:
    """A NAVSIM AbstractAgent in miniature: compute_trajectory(AgentInput) -> Trajectory."""

    def name(self):
        return "cv-navsim"

    def compute_trajectory(self, agent_input):
        st = agent_input.ego_statuses[-1]
        v = math.hypot(float(st.ego_velocity[0]), float(st.ego_velocity[1]))
        return pn.Trajectory(poses=np.array([[(k + 1) * 0.5 * v, 0.0, 0.0] for k in range(8)], dtype=np.float32))


def cv_poses(scene):
    e = scene.ego[scene.current_index]
    v = math.hypot(e[3], e[4])
    return np.array([[(k + 1) * 0.5 * v, 0.0, 0.0] for k in range(8)])


@pytest.fixture(scope="module")
def cv_cli(navsim_spec, work):
    return {m: cli_eval(work / f"bridge-{m}", "--data", navsim_spec, "--split", "all_interval1", "--agent", "constant-velocity",
                        "--metric", m) for m in ("pdms", "epdms")}


def test_trajectory_objects_score_as_cli(navsim_spec, cv_cli):
    src = prix.Source(navsim_spec)
    trajs = {t: pn.Trajectory(poses=cv_poses(src.scene(t, images=False))) for t in src.tokens("all_interval1")}
    for metric in ("pdms", "epdms"):
        cols = prix.Scorer(metric).columns
        for res in (pn.score(navsim_spec, trajs, split="all_interval1", metric=metric),
                    pn.score(src, trajs, metric=metric)):  # the dict's scenes only (here: all of them)
            assert len(res["rows"]) == len(cv_cli[metric])
            for r in res["rows"]:
                assert_row_equal(r, cv_cli[metric][r["token"]], cols, r["token"])
        rows = pn.navsim_rows(res)
        assert {"token", "valid", "no_at_fault_collisions", "drivable_area_compliance", "ego_progress", "score"} <= set(rows[0])
        assert rows[0]["score"] == res["rows"][0]["PDMS" if metric == "pdms" else "EPDMS"]


def test_navsim_agent_scores_as_cli(navsim_spec, cv_cli):
    src = prix.Source(navsim_spec)
    ai = pn.agent_input(src.scene(src.tokens("all_interval1")[0]))
    assert type(ai).__name__ == "AgentInput" and len(ai.ego_statuses) == len(ai.cameras)
    st = ai.ego_statuses[-1]
    assert st.ego_pose.shape == (3,) and st.ego_velocity.shape == (2,) and st.driving_command.shape == (4,)
    np.testing.assert_allclose(st.ego_pose, 0)
    cam = ai.cameras[-1].cam_f0
    assert cam.image is not None and cam.image.dtype == np.uint8 and cam.intrinsics.shape == (3, 3)
    assert ai.cameras[0].cam_f0.image is None  # history frames: no images in prix
    # AgentInput velocities are float32 (NAVSIM's), the CLI's constant velocity reads doubles:
    # compare the PDMS of both, which agree where the float32 rounding moves nothing.
    res = pn.evaluate_agent(ConstantVelocityAgent(), navsim_spec, split="all_interval1", metric="pdms")
    assert all(r["valid"] for r in res["rows"])
    want = cv_cli["pdms"]
    diffs = [abs(r["PDMS"] - float(want[r["token"]]["PDMS"])) for r in res["rows"]]
    assert max(diffs) < 1e-4, max(diffs)
    plans = pn.plan_split(ConstantVelocityAgent(), navsim_spec, "all_interval1")
    assert set(plans) == set(want) and all(isinstance(p, pn.Trajectory) for p in plans.values())


@pytest.mark.parametrize("fmt", ["navsim-v1", "navsim-v2"])
def test_submission_equals_cli(navsim_spec, work, fmt):
    out = work / f"sub-{fmt}"
    metric = "pdms" if fmt == "navsim-v1" else "epdms"
    meta = dict(team_name="Team", authors="A B", email="a@b.c", institution="Inst", country="Nowhere")
    cli_eval(out, "--data", navsim_spec, "--split", "all_interval1", "--agent", "constant-velocity", "--metric", metric,
             "--submission", out / "sub.pkl", "--team-name", meta["team_name"], "--authors", meta["authors"], "--email",
             meta["email"], "--institution", meta["institution"], "--country", meta["country"])
    want = (out / "sub.pkl").read_bytes()
    src = prix.Source(navsim_spec)
    trajs = {t: pn.Trajectory(poses=cv_poses(src.scene(t, images=False))) for t in src.tokens("all_interval1")}
    got = pn.submission_pickle(trajs, second_stage={} if fmt == "navsim-v2" else None, format=fmt, **meta)
    assert got == want
    pn.write_submission(work / f"py-{fmt}.pkl", trajs, format=fmt, **meta)
    assert (work / f"py-{fmt}.pkl").read_bytes() == want
    # What the leaderboard reads back.
    d = StandInUnpickler(io.BytesIO(got)).load()
    assert d["team_name"] == "Team" and d["country / region"] == "Nowhere"
    preds = d["predictions"][0] if fmt == "navsim-v1" else d["first_stage_predictions"][0]
    assert set(preds) == set(trajs)
    t0 = sorted(trajs)[0]
    assert isinstance(preds[t0], pn.Trajectory) and preds[t0].poses.dtype == np.float32 and preds[t0].poses.shape == (8, 3)
    np.testing.assert_array_equal(preds[t0].poses, trajs[t0].poses.astype(np.float32))
    assert preds[t0].trajectory_sampling.num_poses == 8 and preds[t0].trajectory_sampling.interval_length == 0.5


def test_bridge_errors(navsim_spec):
    with pytest.raises(prix.Error, match="dict"):
        pn.score(navsim_spec, [np.zeros((8, 3))])
    with pytest.raises(prix.Error, match="dtype"):
        pn.score(navsim_spec, {"t": pn.Trajectory(poses=np.zeros((8, 3), np.int32))})
    with pytest.raises(prix.Error, match="no poses"):
        pn.score(navsim_spec, {"t": pn.Trajectory(poses=None)})
    with pytest.raises(prix.Error, match="has no scene"):
        pn.score(navsim_spec, {"no-such-token": np.zeros((8, 3))})
    assert json.dumps(pn.NAVSIM_COLUMNS)
