#include "prix/eval/navsim_submission.h"

#include <cmath>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/io/pickle_writer.h"

namespace prix::eval {

namespace {
constexpr int kPoses = 8;  // NAVSIM's Trajectory asserts poses.shape[0] == sampling.num_poses

io::PyRef predictions(const std::map<std::string, std::vector<geom::Pose2>>& trajs, const io::PyRef& cls,
                      const io::PyRef& sampling) {
  std::vector<std::pair<io::PyRef, io::PyRef>> entries;
  entries.reserve(trajs.size());
  for (auto& [token, poses] : trajs) {
    if (token.empty()) throw Error("submission: empty scene token");
    if (poses.size() != kPoses)
      throw Error("submission: scene " + token + " has " + std::to_string(poses.size()) + " poses, NAVSIM needs " +
                  std::to_string(kPoses) + " (4 s at 0.5 s)");
    std::vector<float> v;
    v.reserve(3 * kPoses);
    for (auto& p : poses) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.heading))
        throw Error("submission: scene " + token + " has a non-finite pose");
      v.insert(v.end(), {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.heading)});
    }
    auto state = io::py::str_dict({{"poses", io::py::float32_array({kPoses, 3}, v)}, {"trajectory_sampling", sampling}});
    entries.emplace_back(io::py::str(token), io::py::instance(cls, state));
  }
  return io::py::list({io::py::dict(std::move(entries))});
}
}  // namespace

SubmissionFormat parse_submission_format(const std::string& name) {
  if (name == "navsim-v1") return SubmissionFormat::NavsimV1;
  if (name == "navsim-v2") return SubmissionFormat::NavsimV2;
  throw Error("unknown submission format '" + name + "': use navsim-v1 (PDMS, navtest) or navsim-v2 (EPDMS, two-stage)");
}

const char* submission_format_name(SubmissionFormat f) { return f == SubmissionFormat::NavsimV1 ? "navsim-v1" : "navsim-v2"; }

std::string navsim_submission_pickle(const NavsimSubmission& sub) {
  if (sub.format == SubmissionFormat::NavsimV1 && !sub.second_stage.empty())
    throw Error("submission: navsim-v1 has no second stage (" + std::to_string(sub.second_stage.size()) + " trajectories given)");
  for (auto& [token, poses] : sub.second_stage)
    if (sub.first_stage.count(token)) throw Error("submission: scene " + token + " is in both stages");
  const auto cls = io::py::global("navsim.common.dataclasses", "Trajectory");
  const auto sampling = io::py::instance(
      io::py::global("nuplan.planning.simulation.trajectory.trajectory_sampling", "TrajectorySampling"),
      io::py::str_dict({{"num_poses", io::py::integer(kPoses)},
                        {"time_horizon", io::py::real(4.0)},
                        {"interval_length", io::py::real(0.5)}}));
  std::vector<std::pair<std::string, io::PyRef>> root = {
      {"team_name", io::py::str(sub.meta.team_name)},
      {"authors", io::py::str(sub.meta.authors)},
      {"email", io::py::str(sub.meta.email)},
      {"institution", io::py::str(sub.meta.institution)},
      {"country / region", io::py::str(sub.meta.country)},
  };
  if (sub.format == SubmissionFormat::NavsimV1) {
    root.emplace_back("predictions", predictions(sub.first_stage, cls, sampling));
  } else {
    root.emplace_back("first_stage_predictions", predictions(sub.first_stage, cls, sampling));
    root.emplace_back("second_stage_predictions", predictions(sub.second_stage, cls, sampling));
  }
  try {
    return io::pickle_dumps(io::py::str_dict(std::move(root)));
  } catch (const Error& e) {
    throw Error(std::string("submission: ") + e.what());
  }
}

void write_navsim_submission(const std::string& path, const NavsimSubmission& sub) {
  write_file_atomic(path, navsim_submission_pickle(sub));
}

}  // namespace prix::eval
