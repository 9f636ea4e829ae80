"""The NAVSIM bridge: score a NAVSIM agent's trajectories with prix (no metric cache, no Ray) and
write the leaderboard submission pickle.

Trajectories may be given as NAVSIM's own objects (anything with a ``.poses`` [8, 3] array, such as
``navsim.common.dataclasses.Trajectory``) or as arrays, in a ``{token: ...}`` dict. A NAVSIM agent
(anything with ``compute_trajectory(agent_input)``) can be scored directly: prix builds an
``AgentInput`` for each scene. When the ``navsim`` package is importable its own dataclasses are
used; otherwise the stand-ins below, which carry NAVSIM's class and field names, are.

    import prix.navsim as pn
    result = pn.score("navsim:/data/openscene,split=test,filter=navtest.yaml", {tok: traj, ...},
                      split="navtest", metric="pdms")
    result["summary"]["PDMS"], pn.navsim_rows(result)[0]
    pn.write_submission("submission.pkl", {tok: traj, ...}, team_name="...", ...)

NAVSIM itself is not installed where prix is tested: the bridge is tested against the stand-in
classes of this module, which have NAVSIM's names and fields (tests/python/test_navsim_bridge.py).
"""
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from . import _prix
from ._prix import Error

# ---- stand-ins with NAVSIM's names and fields (navsim.common.dataclasses, nuplan's TrajectorySampling) ----


@dataclass
class TrajectorySampling:
    """nuplan.planning.simulation.trajectory.trajectory_sampling.TrajectorySampling (NAVSIM: 8 poses, 4 s, 0.5 s)."""

    num_poses: int = 8
    time_horizon: float = 4.0
    interval_length: float = 0.5


@dataclass
class Trajectory:
    """navsim.common.dataclasses.Trajectory: poses [num_poses, 3] (x, y, heading; ego rear axle at t = 0)."""

    poses: np.ndarray
    trajectory_sampling: TrajectorySampling = field(default_factory=TrajectorySampling)


@dataclass
class EgoStatus:
    """navsim.common.dataclasses.EgoStatus. ego_pose is in the current ego frame (NAVSIM's local frame)."""

    ego_pose: np.ndarray
    ego_velocity: np.ndarray
    ego_acceleration: np.ndarray
    driving_command: np.ndarray
    in_global_frame: bool = False


@dataclass
class Camera:
    """navsim.common.dataclasses.Camera. prix's calibration is sensor -> ego rear axle; it is stored in
    the sensor2lidar_* fields (NAVSIM's names) unchanged."""

    image: Optional[np.ndarray] = None
    sensor2lidar_rotation: Optional[np.ndarray] = None
    sensor2lidar_translation: Optional[np.ndarray] = None
    intrinsics: Optional[np.ndarray] = None
    distortion: Optional[np.ndarray] = None


_CAMERA_NAMES = ("cam_f0", "cam_l0", "cam_l1", "cam_l2", "cam_r0", "cam_r1", "cam_r2", "cam_b0")


@dataclass
class Cameras:
    """navsim.common.dataclasses.Cameras: one Camera per NAVSIM view (empty Camera where absent)."""

    cam_f0: Camera = field(default_factory=Camera)
    cam_l0: Camera = field(default_factory=Camera)
    cam_l1: Camera = field(default_factory=Camera)
    cam_l2: Camera = field(default_factory=Camera)
    cam_r0: Camera = field(default_factory=Camera)
    cam_r1: Camera = field(default_factory=Camera)
    cam_r2: Camera = field(default_factory=Camera)
    cam_b0: Camera = field(default_factory=Camera)


@dataclass
class AgentInput:
    """navsim.common.dataclasses.AgentInput: per history frame (oldest first, current last) the ego
    status, cameras and lidar. prix holds camera images of the current frame only; earlier frames
    get empty Cameras, and no lidar."""

    ego_statuses: List[EgoStatus]
    cameras: List[Cameras]
    lidars: List[Any] = field(default_factory=list)


def _navsim_classes():
    """NAVSIM's own dataclasses when the navsim package is importable, else the stand-ins."""
    try:  # pragma: no cover - navsim is not installed where prix is tested
        from navsim.common import dataclasses as nd

        return nd.AgentInput, nd.EgoStatus, nd.Cameras, nd.Camera
    except ImportError:
        return AgentInput, EgoStatus, Cameras, Camera


# ---- conversions ----


def poses_of(trajectory) -> np.ndarray:
    """[N, 3] float64 poses of a NAVSIM Trajectory (its .poses), an array or a nested list."""
    poses = getattr(trajectory, "poses", trajectory)
    if poses is None:
        raise Error("trajectory: no poses")
    try:
        a = np.asarray(poses)
    except Exception as e:  # a ragged list, objects
        raise Error(f"trajectory: not an array of poses ({e})") from None
    if a.dtype == np.float32:
        return np.ascontiguousarray(a)
    if a.dtype != np.float64 and not np.issubdtype(a.dtype, np.floating):
        raise Error(f"trajectory: dtype must be float32 or float64, got {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float64)


def trajectories_of(trajectories: Dict[str, Any]) -> Dict[str, np.ndarray]:
    if not isinstance(trajectories, dict):
        raise Error("trajectories: a dict {token: Trajectory or [8, 3] array}")
    return {str(k): poses_of(v) for k, v in trajectories.items()}


def agent_input(scene) -> "AgentInput":
    """NAVSIM's AgentInput for a prix.Scene (ego statuses of every history frame, the current frame's cameras)."""
    AgentInputT, EgoStatusT, CamerasT, CameraT = _navsim_classes()
    hist = scene.history  # [H, 3] in the current ego frame
    ego = scene.ego
    cmd = np.zeros(4, dtype=np.float32)
    cmd[int(scene.command)] = 1.0
    statuses = []
    for i in range(hist.shape[0]):
        statuses.append(EgoStatusT(ego_pose=hist[i].astype(np.float32), ego_velocity=ego[i, 3:5].astype(np.float32),
                                   ego_acceleration=ego[i, 5:7].astype(np.float32), driving_command=cmd.copy()))
    current = {}
    for cam in scene.cameras:
        if cam.name in _CAMERA_NAMES:
            current[cam.name] = CameraT(image=cam.image, sensor2lidar_rotation=np.array(cam.rotation),
                                        sensor2lidar_translation=np.array(cam.translation), intrinsics=cam.intrinsics,
                                        distortion=np.zeros(5, dtype=np.float64))
    cams = [CamerasT(**{n: CameraT() for n in _CAMERA_NAMES}) for _ in range(max(0, hist.shape[0] - 1))]
    cams.append(CamerasT(**{n: current.get(n, CameraT()) for n in _CAMERA_NAMES}))
    return AgentInputT(ego_statuses=statuses, cameras=cams, lidars=[])


# NAVSIM's column names for prix's scenes.csv columns (run_pdm_score's output CSV).
NAVSIM_COLUMNS = {
    "NC": "no_at_fault_collisions", "DAC": "drivable_area_compliance", "DDC": "driving_direction_compliance",
    "TLC": "traffic_light_compliance", "EP": "ego_progress", "TTC": "time_to_collision_within_bound",
    "C": "comfort", "LK": "lane_keeping", "HC": "history_comfort", "EC": "two_frame_extended_comfort",
    "PDMS": "score", "EPDMS": "score",
}


def navsim_rows(result) -> List[Dict[str, Any]]:
    """evaluate()/score() rows renamed as NAVSIM's run_pdm_score CSV names them (token, valid, ..., score)."""
    out = []
    for r in result["rows"]:
        row = {"token": r["token"], "valid": r["valid"]}
        for k, v in r.items():
            if k in NAVSIM_COLUMNS:
                row[NAVSIM_COLUMNS[k]] = v
        out.append(row)
    return out


# ---- scoring ----


def score(data, trajectories, split: Optional[str] = None, metric: str = "pdms", traffic: Optional[str] = None,
          threads: int = 1, two_stage: bool = False, out: Optional[str] = None):
    """Scores {token: Trajectory or [8, 3]} on a source (a --data spec or prix.Source), as `prix eval` would.

    With split: every scene of the split (a scene without a trajectory is an invalid row, as in the
    CLI). Without: the dict's scenes, in token order. EPDMS pairs consecutive scenes of a log for EC.
    -> prix.evaluate's {'rows', 'summary'[, 'two_stage']}."""
    trajs = trajectories_of(trajectories)
    if split is not None:
        return _prix.evaluate(data, split=split, trajectories=trajs, metric=metric, traffic=traffic, threads=threads,
                              two_stage=two_stage, out=out)
    if two_stage:
        raise Error("two_stage needs split (the split's two-stage groups)")
    src = data if isinstance(data, _prix.Source) else _prix.Source(data)
    scenes = [src.scene(t, images=False) for t in sorted(trajs)]
    return _prix.evaluate(scenes=scenes, trajectories=trajs, metric=metric, traffic=traffic, threads=threads, out=out)


class _AgentAdapter:
    """A NAVSIM agent (compute_trajectory(agent_input)) as a prix agent (scene -> [8, 3])."""

    inputs = "sensors"

    def __init__(self, agent):
        self.agent = agent
        self.name = getattr(agent, "name", lambda: type(agent).__name__)
        self.name = self.name() if callable(self.name) else str(self.name)

    def plan(self, scene):
        return poses_of(self.agent.compute_trajectory(agent_input(scene)))


def evaluate_agent(agent, data, split: str, metric: str = "pdms", traffic: Optional[str] = None, threads: int = 1,
                   out: Optional[str] = None):
    """Runs a NAVSIM agent (compute_trajectory(AgentInput) -> Trajectory) on every scene of a split and scores it."""
    return _prix.evaluate(data, split=split, agent=_AgentAdapter(agent), metric=metric, traffic=traffic, threads=threads,
                          out=out)


def plan_split(agent, data, split: str) -> Dict[str, Trajectory]:
    """{token: Trajectory} of a NAVSIM agent over a split (e.g. for write_submission)."""
    src = data if isinstance(data, _prix.Source) else _prix.Source(data)
    out = {}
    for t in src.tokens(split):
        out[t] = agent.compute_trajectory(agent_input(src.scene(t, images=True)))
    return out


# ---- submission ----


def submission_pickle(trajectories, second_stage=None, format: str = "navsim-v1", team_name: str = "", authors: str = "",
                      email: str = "", institution: str = "", country: str = "") -> bytes:
    """NAVSIM's leaderboard pickle (bytes) of {token: Trajectory or [8, 3]} (navsim-v1), or first-stage
    trajectories plus second_stage (navsim-v2). Loading it needs navsim and nuplan-devkit (or stand-ins)."""
    return _prix.submission_pickle(trajectories_of(trajectories),
                                   trajectories_of(second_stage) if second_stage is not None else None, format,
                                   team_name, authors, email, institution, country)


def write_submission(path, trajectories, second_stage=None, format: str = "navsim-v1", team_name: str = "",
                     authors: str = "", email: str = "", institution: str = "", country: str = "") -> None:
    """Writes submission_pickle(...) atomically to path."""
    _prix.write_submission(str(path), trajectories_of(trajectories),
                           trajectories_of(second_stage) if second_stage is not None else None, format, team_name,
                           authors, email, institution, country)
