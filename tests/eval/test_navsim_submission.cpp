// NAVSIM leaderboard submission pickles: the writer's contract (keys, Trajectory / TrajectorySampling
// state, stages, refusals), read back by our reader and by CPython's pickle with stand-in classes
// for navsim.common.dataclasses.Trajectory and nuPlan's TrajectorySampling; and `prix eval
// --submission` end to end on a small world dataset.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "../common/run_command.h"
#include "../common/fixture_python.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/navsim_submission.h"
#include "prix/io/pickle.h"

using namespace prix;
using namespace prix::eval;
namespace fs = std::filesystem;

namespace {
const std::string& kPython = test_support::fixture_python();
using test_support::python_has_numpy;

fs::path tmp_dir() {
  fs::path d = fs::temp_directory_path() / ("prix_submission_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// Stand-ins for the two classes the file names, in fake modules, the way NAVSIM defines them
// (dataclasses; the Trajectory checks of its __post_init__ are re-run on what was loaded).
const char* kStandIns = R"(
import pickle, sys, types, json, math
import numpy as np
from dataclasses import dataclass
from typing import Optional
for n in ['navsim', 'navsim.common', 'navsim.common.dataclasses', 'nuplan', 'nuplan.planning', 'nuplan.planning.simulation',
          'nuplan.planning.simulation.trajectory', 'nuplan.planning.simulation.trajectory.trajectory_sampling']:
    sys.modules[n] = types.ModuleType(n)
@dataclass
class TrajectorySampling:
    num_poses: Optional[int] = None
    time_horizon: Optional[float] = None
    interval_length: Optional[float] = None
    def __hash__(self):
        return hash((self.num_poses, self.time_horizon, self.interval_length))
TrajectorySampling.__module__ = 'nuplan.planning.simulation.trajectory.trajectory_sampling'
sys.modules[TrajectorySampling.__module__].TrajectorySampling = TrajectorySampling
@dataclass
class Trajectory:
    poses: np.ndarray
    trajectory_sampling: TrajectorySampling = TrajectorySampling(time_horizon=4, interval_length=0.5)
Trajectory.__module__ = 'navsim.common.dataclasses'
sys.modules[Trajectory.__module__].Trajectory = Trajectory
def check_trajectory(t):
    assert type(t) is Trajectory, type(t)
    assert set(vars(t)) == {'poses', 'trajectory_sampling'}, vars(t)
    assert t.poses.dtype == np.float32 and t.poses.ndim == 2 and t.poses.shape == (8, 3), (t.poses.dtype, t.poses.shape)
    s = t.trajectory_sampling
    assert type(s) is TrajectorySampling and vars(s) == {'num_poses': 8, 'time_horizon': 4.0, 'interval_length': 0.5}, vars(s)
    assert type(s.num_poses) is int and type(s.time_horizon) is float
    assert t.poses.shape[0] == s.num_poses
with open(sys.argv[1], 'rb') as f:
    sub = pickle.load(f)
)";

void python_check(const std::string& pkl, const std::string& code, const std::string& extra_arg = "") {
  const fs::path script = tmp_dir() / "check.py";
  write_file_atomic(script.string(), std::string(kStandIns) + code + "\nprint('ok')\n");
  auto r = test_support::run_command(kPython + " " + script.string() + " " + pkl + " " + extra_arg);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("ok"), std::string::npos) << r.out;
}

std::vector<geom::Pose2> poses(double base) {
  std::vector<geom::Pose2> p;
  for (int k = 0; k < 8; ++k) p.push_back({base + k, -0.25 * k, 0.01 * k});
  return p;
}

NavsimSubmission sample(SubmissionFormat f) {
  NavsimSubmission s;
  s.format = f;
  s.meta = {"<a href=https://example.org/prix>prix</a>", "A. One, B. Two", "a@example.org", "Uni \xc3\xa9", "Germany"};
  s.first_stage["aaaaaaaaaaaaaaaa"] = poses(1);
  s.first_stage["bbbbbbbbbbbbbbbb"] = poses(2);
  if (f == SubmissionFormat::NavsimV2) s.second_stage["ccccccccccccccccc"] = poses(3);
  return s;
}
}  // namespace

TEST(NavsimSubmission, V1ReadByOurReader) {
  const std::string b = navsim_submission_pickle(sample(SubmissionFormat::NavsimV1));
  auto pk = io::unpickle(b, "submission.pkl");
  const io::Value* r = pk->root();
  ASSERT_EQ(r->kind, io::Value::Kind::Dict);
  std::vector<std::string> keys;
  for (auto& [k, v] : r->entries) keys.push_back(k->s);
  EXPECT_EQ(keys, (std::vector<std::string>{"team_name", "authors", "email", "institution", "country / region", "predictions"}));
  EXPECT_EQ(r->get("country / region")->s, "Germany");
  const io::Value* preds = r->get("predictions");
  ASSERT_EQ(preds->kind, io::Value::Kind::List);
  ASSERT_EQ(preds->items.size(), 1u);
  const io::Value* d = preds->items[0];
  ASSERT_EQ(d->entries.size(), 2u);
  const io::Value* t = d->get("bbbbbbbbbbbbbbbb");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->kind, io::Value::Kind::Object);
  EXPECT_EQ(t->s, "navsim.common.dataclasses.Trajectory");
  const io::NdArray& a = *t->state->get("poses")->array;
  EXPECT_EQ(a.descr, "<f4");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{8, 3}));
  std::vector<float> v(24);
  std::memcpy(v.data(), a.bytes.data(), 96);
  EXPECT_EQ(v[0], 2.0f);
  EXPECT_EQ(v[3 * 7 + 1], -1.75f);
  EXPECT_EQ(v[3 * 7 + 2], 0.07f);
  const io::Value* ts = t->state->get("trajectory_sampling");
  EXPECT_EQ(ts->s, "nuplan.planning.simulation.trajectory.trajectory_sampling.TrajectorySampling");
  EXPECT_EQ(ts->state->get("num_poses")->i, 8);
  EXPECT_EQ(ts->state->get("time_horizon")->f, 4.0);
  EXPECT_EQ(ts->state->get("interval_length")->f, 0.5);
  EXPECT_EQ(d->get("aaaaaaaaaaaaaaaa")->state->get("trajectory_sampling"), ts);  // one shared sampling object
}

TEST(NavsimSubmission, V1AndV2LoadInPythonWithStandInClasses) {
  if (!python_has_numpy()) GTEST_SKIP() << kPython << " has no NumPy";
  const std::string p1 = (tmp_dir() / "v1.pkl").string(), p2 = (tmp_dir() / "v2.pkl").string();
  write_navsim_submission(p1, sample(SubmissionFormat::NavsimV1));
  write_navsim_submission(p2, sample(SubmissionFormat::NavsimV2));
  const std::string common = R"(
assert sub['team_name'] == '<a href=https://example.org/prix>prix</a>' and sub['authors'] == 'A. One, B. Two'
assert sub['email'] == 'a@example.org' and sub['institution'] == 'Uni \u00e9' and sub['country / region'] == 'Germany'
def poses(base):
    return np.array([[base + k, -0.25 * k, 0.01 * k] for k in range(8)], dtype=np.float32)
)";
  python_check(p1, common + R"(
assert list(sub) == ['team_name', 'authors', 'email', 'institution', 'country / region', 'predictions'], list(sub)
# what run_pdm_score_from_submission.py (v1.1) does with it
agent_output_list = sub['predictions']
assert len(agent_output_list) == 1
out = agent_output_list[0]
assert sorted(out) == ['aaaaaaaaaaaaaaaa', 'bbbbbbbbbbbbbbbb']
for tok, base in [('aaaaaaaaaaaaaaaa', 1), ('bbbbbbbbbbbbbbbb', 2)]:
    check_trajectory(out[tok])
    assert (out[tok].poses == poses(base)).all(), out[tok].poses
assert out['aaaaaaaaaaaaaaaa'].trajectory_sampling is out['bbbbbbbbbbbbbbbb'].trajectory_sampling
)");
  python_check(p2, common + R"(
assert list(sub) == ['team_name', 'authors', 'email', 'institution', 'country / region', 'first_stage_predictions',
                     'second_stage_predictions'], list(sub)
# what run_pdm_score_from_submission.py (v2.x) does with it
first, second = sub['first_stage_predictions'], sub['second_stage_predictions']
assert len(first) == 1 and len(second) == 1
first, second = first[0], second[0]
assert sorted(first) == ['aaaaaaaaaaaaaaaa', 'bbbbbbbbbbbbbbbb'] and list(second) == ['ccccccccccccccccc']
check_trajectory(second['ccccccccccccccccc'])
assert (second['ccccccccccccccccc'].poses == poses(3)).all()
)");
}

TEST(NavsimSubmission, RefusesWhatTheServerCouldNotUse) {
  auto s = sample(SubmissionFormat::NavsimV1);
  s.first_stage["short"] = std::vector<geom::Pose2>(7);
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  s = sample(SubmissionFormat::NavsimV1);
  s.first_stage["nan"] = poses(0);
  s.first_stage["nan"][3].y = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  s = sample(SubmissionFormat::NavsimV1);
  s.second_stage["x"] = poses(0);  // v1 has one stage
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  s = sample(SubmissionFormat::NavsimV2);
  s.second_stage["aaaaaaaaaaaaaaaa"] = poses(0);  // in both stages
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  s = sample(SubmissionFormat::NavsimV1);
  s.meta.team_name = "bad \xff";
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  s = sample(SubmissionFormat::NavsimV1);
  s.first_stage[""] = poses(0);
  EXPECT_THROW(navsim_submission_pickle(s), Error);
  EXPECT_THROW(parse_submission_format("navsim-v3"), Error);
  EXPECT_EQ(parse_submission_format("navsim-v2"), SubmissionFormat::NavsimV2);
  // nothing half-written on failure
  const std::string p = (tmp_dir() / "refused.pkl").string();
  fs::remove(p);
  s = sample(SubmissionFormat::NavsimV1);
  s.first_stage["short"] = std::vector<geom::Pose2>(7);
  EXPECT_THROW(write_navsim_submission(p, s), Error);
  EXPECT_FALSE(fs::exists(p));
}

// `prix eval --data W --agent constant-velocity --submission x.pkl`: every scene of the split, with
// the constant-velocity poses recomputed in Python from scene.json; a trajectories-file agent's
// poses come through exactly (as float32); bad uses give one error line.
TEST(NavsimSubmissionCli, EvalWritesTheSubmission) {
  if (!fs::exists(PRIX_BINARY)) GTEST_SKIP() << "prix binary not built";
  if (!python_has_numpy()) GTEST_SKIP() << kPython << " has no NumPy";
  const fs::path dir = tmp_dir() / "cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cfg = (dir / "w.yaml").string();
  write_file_atomic(cfg, "camera:\n  render: false\nsplits:\n  val_fraction: 0\n  test_fraction: 0.5\n");
  const std::string w = (dir / "w").string();
  auto g = test_support::run_command(std::string(PRIX_BINARY) + " world generate --config " + cfg +
                                     " --scenes 8 --seed 4 --no-progress --out " + w);
  ASSERT_EQ(g.code, 0) << g.out;
  const std::string pkl = (dir / "sub" / "x.pkl").string();
  auto r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + w +
                                     " --split test --agent constant-velocity --no-progress --no-report --worst 0 --out " +
                                     (dir / "r").string() + " --submission " + pkl +
                                     " --team-name T --authors 'A B' --email e@x --institution I --country 'Some Country'");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("submission: "), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("not set"), std::string::npos) << r.out;
  python_check(pkl, R"(
import os
w = sys.argv[2]
tokens = [t for t in open(os.path.join(w, 'splits', 'test.txt')).read().split() if t]
assert len(tokens) >= 3
assert sub['team_name'] == 'T' and sub['authors'] == 'A B' and sub['country / region'] == 'Some Country'
pred = sub['predictions'][0]
assert sorted(pred) == sorted(tokens), (sorted(pred), tokens)
for tok in tokens:
    t = pred[tok]
    check_trajectory(t)
    scene = json.load(open(os.path.join(w, 'scenes', tok, 'scene.json')))
    vx, vy = scene['ego'][scene['current_index']]['v']
    speed = math.hypot(vx, vy)
    want = np.array([[(k + 1) * 0.5 * speed, 0, 0] for k in range(8)], dtype=np.float32)
    assert np.allclose(t.poses, want, rtol=1e-6, atol=1e-6), (tok, t.poses, want)
# byte for byte what CPython writes for the same dict (NAVSIM's script: pickle.dump, one sampling object)
ts = TrajectorySampling(8, 4.0, 0.5)
same = dict(sub)
same['predictions'] = [{tok: Trajectory(t.poses, ts) for tok, t in pred.items()}]
assert pickle.dumps(same) == open(sys.argv[1], 'rb').read()
)", w);
  // a trajectories file: its poses, exactly (float32), for every token; EPDMS -> navsim-v2
  std::vector<std::string> tokens;
  {
    std::ifstream f(w + "/splits/test.txt");
    for (std::string t; std::getline(f, t);)
      if (!t.empty()) tokens.push_back(t);
  }
  std::string json = "{";
  for (size_t i = 0; i < tokens.size(); ++i) {
    json += (i ? ",\"" : "\"") + tokens[i] + "\": [";
    for (int k = 0; k < 8; ++k)
      json += (k ? "," : "") + std::string("[") + std::to_string((k + 1) * 1.1 + i) + "," + std::to_string(0.1 * k) + "," +
              std::to_string(-0.01 * k) + "]";
    json += "]";
  }
  const std::string trajs = (dir / "trajs.json").string();
  write_file_atomic(trajs, json + "}");
  const std::string pkl2 = (dir / "y.pkl").string();
  r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split test --agent " + trajs +
                                " --metric epdms --no-progress --no-report --worst 0 --out " + (dir / "r2").string() +
                                " --submission " + pkl2);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("--team-name, --authors, --email, --institution, --country not set"), std::string::npos) << r.out;
  python_check(pkl2, R"(
trajs = json.load(open(sys.argv[2]))
assert list(sub)[-2:] == ['first_stage_predictions', 'second_stage_predictions'] and sub['team_name'] == ''
first, second = sub['first_stage_predictions'][0], sub['second_stage_predictions'][0]
assert second == {} and sorted(first) == sorted(trajs)
for tok, p in trajs.items():
    check_trajectory(first[tok])
    assert (first[tok].poses == np.array(p, dtype=np.float32)).all(), (tok, first[tok].poses, p)
)", trajs);
  // bad uses: one error line, nothing written
  auto one_line = [](const test_support::CommandResult& c, const std::string& what) {
    EXPECT_NE(c.code, 0) << c.out;
    EXPECT_EQ(std::count(c.out.begin(), c.out.end(), '\n'), 1) << c.out;
    EXPECT_NE(c.out.find(what), std::string::npos) << c.out;
  };
  const std::string base = std::string(PRIX_BINARY) + " eval --no-progress --out " + (dir / "r3").string();
  one_line(test_support::run_command(base + " --cases " + PRIX_FIXTURES_DIR + "/golden/navsim-v1.1 --submission " +
                                     (dir / "z.pkl").string()),
           "--submission writes NAVSIM's leaderboard file");
  one_line(test_support::run_command(base + " --data " + w + " --agent expert --submission " + (dir / "z.pkl").string() +
                                     " --submission-format navsim-v3"),
           "unknown submission format 'navsim-v3'");
  one_line(test_support::run_command(base + " --data " + w + " --agent expert --submission " + (dir / "z.pkl").string() +
                                     " --team-name \"$(printf 'x\\377')\""),
           "not valid UTF-8");
  one_line(test_support::run_command(base + " --data " + w + " --agent expert --submission-format navsim-v1"),
           "--submission-format needs --submission FILE");
  EXPECT_FALSE(fs::exists(dir / "z.pkl"));
}
