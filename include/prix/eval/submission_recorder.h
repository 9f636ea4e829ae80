// What an agent planned per scene while a split was scored, turned into NAVSIM's submission
// (`prix eval --submission`): every scene of the split, scored or not — a leaderboard split has no
// logged future to score against — as NAVSIM's run_create_submission_pickle.py would collect it.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "prix/eval/navsim_submission.h"
#include "prix/eval/runner.h"
#include "prix/scene/source.h"

namespace prix::eval {

class SubmissionRecorder {
 public:
  SubmissionRecorder();
  // The agent function, recording each scene's plan. EPDMS also plans each scene's previous frame
  // (for EC), right after the scene itself and on the same worker thread: that plan belongs to
  // another moment and is not recorded for the scene.
  AgentFn wrap(AgentFn agent) const;

  struct Collected {
    NavsimSubmission submission;
    size_t missing = 0;         // scenes left out: no plan
    std::string first_missing;  // "token: why"
  };
  // The submission of the split `ids` (`res` their results, in the same order): the recorded plan,
  // else `plan_unscored(scene)` where given (scenes the scorer refused), else left out. v2 puts the
  // synthetic scenes in the second stage.
  Collected collect(const std::vector<std::string>& ids, const std::vector<SceneResult>& res,
                    const std::function<std::vector<geom::Pose2>(const scene::Scene&)>& plan_unscored,
                    const scene::SceneSource& source, SubmissionFormat format, const SubmissionMeta& meta) const;

 private:
  struct State {
    std::mutex m;
    std::map<std::string, std::vector<geom::Pose2>> by_token;
  };
  std::shared_ptr<State> state_;
};

}  // namespace prix::eval
