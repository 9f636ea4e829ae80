// NAVSIM's leaderboard submission file, written without Python: the pickle that NAVSIM's
// navsim/planning/script/run_create_submission_pickle.py writes and the server (and
// run_pdm_score_from_submission.py) reads with `pickle.load`.
//
// The pickled dict holds "team_name", "authors", "email", "institution", "country / region"
// (str) and the predictions, each a one-element list (NAVSIM's "one seed") of {token: Trajectory}:
//   navsim-v1 (v1.1 branch, PDMS / navtest):   "predictions": [ {...} ]
//   navsim-v2 (v2.x, EPDMS two-stage):         "first_stage_predictions": [ {original scenes} ],
//                                              "second_stage_predictions": [ {synthetic scenes} ]
// A Trajectory is navsim.common.dataclasses.Trajectory with __dict__ {"poses": float32 ndarray
// [8, 3] (x, y, heading; ego rear axle at t = 0, m / rad), "trajectory_sampling": nuPlan's
// TrajectorySampling {"num_poses": 8, "time_horizon": 4.0, "interval_length": 0.5}} (the
// values its __post_init__ leaves for TrajectorySampling(time_horizon=4, interval_length=0.5)),
// one sampling object shared by every trajectory. Loading it needs navsim and nuplan-devkit
// importable (or stand-ins for those two classes). Torch-free.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "prix/geom/types.h"

namespace prix::eval {

enum class SubmissionFormat { NavsimV1, NavsimV2 };

struct SubmissionMeta {
  std::string team_name, authors, email, institution, country;  // "country / region" in the file
};

struct NavsimSubmission {
  SubmissionMeta meta;
  SubmissionFormat format = SubmissionFormat::NavsimV1;
  // token -> 8 poses at 0.5 s (ego frame). v1: every prediction; v2: the original scenes.
  std::map<std::string, std::vector<geom::Pose2>> first_stage;
  // v2 only: the synthetic (second-stage) scenes; must be empty for v1.
  std::map<std::string, std::vector<geom::Pose2>> second_stage;
};

// "navsim-v1" / "navsim-v2"; throws prix::Error listing both for anything else.
SubmissionFormat parse_submission_format(const std::string& name);
const char* submission_format_name(SubmissionFormat f);

// The pickle bytes. Throws prix::Error naming the token for a trajectory that is not 8 finite
// poses, an empty token, a token in both stages, second-stage entries in v1, or text that is not
// UTF-8.
std::string navsim_submission_pickle(const NavsimSubmission& sub);

// Writes it atomically (temp file + rename). Throws FileError / Error.
void write_navsim_submission(const std::string& path, const NavsimSubmission& sub);

}  // namespace prix::eval
