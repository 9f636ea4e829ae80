#include "prix/eval/submission_recorder.h"

namespace prix::eval {

namespace {
thread_local const scene::Scene* t_previous_frame = nullptr;
}  // namespace

SubmissionRecorder::SubmissionRecorder() : state_(std::make_shared<State>()) {}

AgentFn SubmissionRecorder::wrap(AgentFn agent) const {
  return [agent = std::move(agent), st = state_](const scene::Scene& s, const SceneScorer& sc) {
    const bool previous = &s == t_previous_frame;
    t_previous_frame = previous ? nullptr : s.previous_frame.get();
    auto traj = agent(s, sc);
    if (!previous) {
      std::lock_guard<std::mutex> lock(st->m);
      st->by_token[s.token] = traj;
    }
    return traj;
  };
}

SubmissionRecorder::Collected SubmissionRecorder::collect(const std::vector<std::string>& ids, const std::vector<SceneResult>& res,
                                                          const std::function<std::vector<geom::Pose2>(const scene::Scene&)>& plan_unscored,
                                                          const scene::SceneSource& source, SubmissionFormat format,
                                                          const SubmissionMeta& meta) const {
  Collected out;
  out.submission.meta = meta;
  out.submission.format = format;
  for (size_t i = 0; i < ids.size(); ++i) {
    const std::string& token = ids[i];
    std::vector<geom::Pose2> traj;
    std::string why;
    auto it = state_->by_token.find(token);
    if (it != state_->by_token.end()) {
      traj = it->second;
    } else if (plan_unscored) {
      try {
        traj = plan_unscored(source.load(token, false));
      } catch (const std::exception& e) {
        why = e.what();
      }
    } else {
      why = res[i].error.empty() ? "not planned" : res[i].error;
    }
    if (why.empty() && traj.size() != 8) why = "trajectory has " + std::to_string(traj.size()) + " poses, NAVSIM needs 8";
    if (!why.empty()) {
      if (!out.missing++) out.first_missing = token + ": " + why;
      continue;
    }
    // NAVSIM's second stage holds the synthetic scenes; v1 has only one stage.
    auto& stage = format == SubmissionFormat::NavsimV2 && res[i].synthetic ? out.submission.second_stage : out.submission.first_stage;
    stage[token] = std::move(traj);
  }
  return out;
}

}  // namespace prix::eval
