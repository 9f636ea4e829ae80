// prix drive's runner: a misbehaving agent ends its own route (scored 0, reason kept), never the
// run; the same drive gives the same bytes; an interrupted run resumed gives the uninterrupted
// run's outputs.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <cstdlib>
#include <stdexcept>

#include "../common/scratch.h"
#include "../common/small_world.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/drive_runner.h"
#include "prix/eval/runner.h"
#include "prix/world/dataset.h"

namespace {
using namespace prix;
using namespace prix::eval;

world::WorldConfig quiet_world() {
  world::WorldConfig c;
  c.render = false;
  return c;
}

// Plans like constant velocity until `fail_at` replans, then misbehaves as told.
class BadAgent final : public Agent {
 public:
  enum Mode { Throw, NaN, ShortPlan };
  BadAgent(Mode m, int fail_at) : mode_(m), fail_at_(fail_at) {}
  std::string name() const override { return "bad"; }
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override {
    Plan p = constant_velocity_trajectory(*f.scene);
    if (calls_++ < fail_at_) return p;
    if (mode_ == Throw) throw std::runtime_error("model exploded");
    if (mode_ == NaN) p[3].y = std::numeric_limits<double>::quiet_NaN();
    if (mode_ == ShortPlan) p.pop_back();
    return p;
  }

 private:
  Mode mode_;
  int fail_at_, calls_ = 0;
};

const char* kToken = "0000000000000007";

TEST(Drive, AMisbehavingAgentEndsItsRouteWithAReason) {
  const auto cfg = quiet_world();
  DriveOptions o;
  o.duration_s = 5;
  for (auto [mode, words] : {std::pair<BadAgent::Mode, const char*>{BadAgent::Throw, "model exploded"},
                             {BadAgent::NaN, "not finite"},
                             {BadAgent::ShortPlan, "7 poses, expected 8"}}) {
    BadAgent a(mode, 3);
    const RouteResult r = drive_route(cfg, kToken, a, o);
    EXPECT_TRUE(r.failed);
    EXPECT_NE(r.failure.find(words), std::string::npos) << r.failure;
    EXPECT_EQ(r.failure_step, 15);  // the fourth replan at 2 Hz
    EXPECT_EQ(r.cls(), 0.0);
    EXPECT_EQ(r.driving_score(), 0.0);
    ASSERT_FALSE(r.scores.infractions.empty());
    EXPECT_EQ(r.scores.infractions.back().kind, "agent_failure");
  }
  // The summary counts it as a zero, not as a missing scene.
  BadAgent a(BadAgent::Throw, 0);
  auto bad = drive_route(cfg, kToken, a, o);
  auto cv = make_constant_velocity_agent();
  auto good = drive_route(cfg, kToken, *cv, o);
  const DriveSummary s = summarize_routes({bad, good});
  EXPECT_EQ(s.routes, 2);
  EXPECT_EQ(s.failed, 1);
  EXPECT_NEAR(s.cls, good.cls() / 2, 1e-12);
}

// Drives a circular arc of curvature `kappa` at the speed it sees, and keeps the status it gets.
class ArcAgent final : public Agent {
 public:
  explicit ArcAgent(double kappa) : kappa_(kappa) {}
  std::string name() const override { return "arc"; }
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override {
    const auto& e = f.scene->current();
    seen.push_back(e);
    Plan p;
    for (int i = 1; i <= 8; ++i) {
      const double s = e.vx * 0.5 * i;
      p.push_back({std::sin(kappa_ * s) / kappa_, (1 - std::cos(kappa_ * s)) / kappa_, kappa_ * s});
    }
    return p;
  }
  std::vector<scene::EgoState> seen;

 private:
  double kappa_;
};

// The status an agent gets in closed loop is the world's: in a bend its lateral acceleration is
// the centripetal v^2 kappa (what the dataset's scenes carry), not the tracker's bookkeeping 0.
TEST(Drive, TheStatusInABendCarriesTheCentripetalAcceleration) {
  const auto cfg = quiet_world();
  DriveOptions o;
  o.duration_s = 5;
  const double kappa = 0.01;  // a 100 m radius: the tracker settles on it within the first plan
  ArcAgent a(kappa);
  drive_route(cfg, kToken, a, o);
  ASSERT_EQ(a.seen.size(), 10u);
  for (size_t i = 3; i < a.seen.size(); ++i) {
    const double v = a.seen[i].vx;
    ASSERT_GT(v, 2.0);
    EXPECT_NEAR(a.seen[i].ay, v * v * kappa, 0.1 * v * v * kappa) << "replan " << i;
    EXPECT_EQ(a.seen[i].vy, 0.0);
  }
}

TEST(Drive, SameDriveSameBytesAndJsonRoundTrips) {
  const auto cfg = quiet_world();
  DriveOptions o;
  o.duration_s = 8;
  auto a = make_pdm_closed_agent();
  const RouteResult r1 = drive_route(cfg, kToken, *a, o), r2 = drive_route(cfg, kToken, *a, o);
  EXPECT_EQ(route_to_json(r1), route_to_json(r2));
  EXPECT_EQ(r1.steps, 80);
  EXPECT_EQ(r1.trace.ego.size(), 81u);
  EXPECT_EQ(r1.plans.size(), 16u);
  const RouteResult back = route_from_json(route_to_json(r1), "mem");
  EXPECT_EQ(route_to_json(back), route_to_json(r1));
  EXPECT_THROW(route_from_json("{\"format\": \"other\"}", "x.json"), Error);
  EXPECT_THROW(route_from_json("{", "x.json"), Error);
}

TEST(Drive, ResumedRunEqualsAnUninterruptedOne) {
  const auto cfg = quiet_world();
  const std::vector<std::string> tokens = {"0000000000000003", "0000000000000004", "0000000000000005"};
  auto cv = make_constant_velocity_agent();
  DriveRunOptions ro;
  ro.drive.duration_s = 6;
  ro.progress = false;
  const std::string full = test_support::scratch_path("drive_full"), cut = test_support::scratch_path("drive_cut");
  std::filesystem::remove_all(full), std::filesystem::remove_all(cut);
  ro.routes_dir = full + "/routes/cv";
  ro.threads = 2;
  write_drive_outputs(full, {{"cv", drive_split(cfg, tokens, *cv, ro)}}, {"world:x", "test", ro.drive});
  // "Killed" after the first two routes: only their files exist; resume drives the third.
  ro.routes_dir = cut + "/routes/cv";
  ro.threads = 1;
  drive_split(cfg, {tokens[0], tokens[1]}, *cv, ro);
  ro.resume = true;
  write_drive_outputs(cut, {{"cv", drive_split(cfg, tokens, *cv, ro)}}, {"world:x", "test", ro.drive});
  EXPECT_EQ(read_file(full + "/routes.csv"), read_file(cut + "/routes.csv"));
  EXPECT_EQ(read_file(full + "/summary.json"), read_file(cut + "/summary.json"));
  EXPECT_EQ(read_file(full + "/infractions.csv"), read_file(cut + "/infractions.csv"));
  std::filesystem::remove_all(full), std::filesystem::remove_all(cut);
}

TEST(Drive, OptionsAreChecked) {
  DriveOptions o;
  o.replan_hz = 3;
  EXPECT_THROW(check_drive_options(o), Error);
  o.replan_hz = 10;
  EXPECT_NO_THROW(check_drive_options(o));
  o.duration_s = 0;
  EXPECT_THROW(check_drive_options(o), Error);
  EXPECT_EQ(drive_agent_folder("../checkpoint a/b"), "_._checkpoint_a_b");  // no "/", no leading dot
}

}  // namespace

namespace {
// `prix drive` killed with SIGKILL mid-run and resumed gives the uninterrupted run's bytes.
TEST(DriveCli, KillNineAndResumeEqualsAnUninterruptedRun) {
  namespace fs = std::filesystem;
  const std::string w = test_support::unrendered_world("drive_kill_world", 40, 9);
  const std::string full = test_support::scratch_path("drive_kill_full"), cut = test_support::scratch_path("drive_kill_cut");
  fs::remove_all(full), fs::remove_all(cut);
  const std::string base = std::string(PRIX_BINARY) + " drive --data world:" + w +
                           " --split train --agent pdm-closed --duration-s 6 --replays 0 --no-progress --threads 1 --out ";
  ASSERT_EQ(std::system((base + full + " > /dev/null 2>&1").c_str()), 0);
  // The same run, killed (SIGKILL, no cleanup) once a few routes are on disk.
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", ("exec " + base + cut + " > /dev/null 2>&1").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const std::string routes = cut + "/routes/pdm-closed";
  for (int i = 0; i < 600; ++i) {
    size_t n = 0;
    if (fs::exists(routes))
      for (auto& e : fs::directory_iterator(routes)) n += e.path().extension() == ".json";
    if (n >= 3) break;
    usleep(50 * 1000);
  }
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run finished before it could be killed";
  EXPECT_FALSE(fs::exists(cut + "/routes.csv"));  // nothing looks complete
  // A second run without --resume refuses to mix with the first's routes; with it, it finishes them.
  EXPECT_NE(std::system((base + cut + " > /dev/null 2>&1").c_str()), 0);
  ASSERT_EQ(std::system((base + cut + " --resume > /dev/null 2>&1").c_str()), 0);
  for (const char* f : {"routes.csv", "infractions.csv"}) EXPECT_EQ(read_file(full + "/" + f), read_file(cut + "/" + f)) << f;
  fs::remove_all(full), fs::remove_all(cut), fs::remove_all(w);
}
}  // namespace
