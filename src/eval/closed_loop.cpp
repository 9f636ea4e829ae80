#include "prix/eval/closed_loop.h"

#include <chrono>
#include <cmath>

#include "prix/core/error.h"
#include "prix/eval/simulation.h"

namespace prix::eval {

void check_drive_options(const DriveOptions& o) {
  if (!(o.duration_s > 0 && o.duration_s <= 60))
    throw Error("--duration-s " + std::to_string(o.duration_s) + " must be in (0, 60] seconds");
  const double every = 10.0 / o.replan_hz;
  if (!(o.replan_hz > 0) || std::abs(every - std::round(every)) > 1e-9 || std::round(every) < 1 || std::round(every) > 40)
    throw Error("--replan-hz " + std::to_string(o.replan_hz) +
                " must be 10 / n Hz with n = 1..40 (10, 5, 2, 1, ... 0.25): the world steps at 10 Hz and a plan covers 4 s");
}

double RouteResult::cls() const { return failed ? 0.0 : 100.0 * scores.nuplan.score; }
double RouteResult::driving_score() const { return failed ? 0.0 : 100.0 * scores.b2d.driving_score; }

namespace {

// The tracker's state as the world's ego state (ego-frame velocity / acceleration), the agent's
// status from then on. Lateral acceleration is the bicycle's centripetal v * yaw rate (= v^2 kappa),
// as the world's scenes give it (v^2 kappa of the path): the tracker's own `ay` is nuPlan's state
// bookkeeping, always 0, and a status reading 0 in every bend told the planners the road was
// straight (both learned planners read the bend off it and under-steered from the second plan on).
scene::EgoState ego_state_of(const SimState& s, int64_t time_us) {
  scene::EgoState e;
  e.rear_axle = {s.x, s.y, s.heading};
  e.vx = s.vx, e.vy = s.vy, e.ax = s.ax, e.ay = s.vx * s.yaw_rate;
  e.time_us = time_us;
  return e;
}

}  // namespace

RouteResult drive_route(const world::WorldConfig& cfg, const std::string& token, Agent& agent, const DriveOptions& opt) {
  check_drive_options(opt);
  const auto t0 = std::chrono::steady_clock::now();
  RouteResult r;
  r.token = token;
  world::RolloutOptions ro;
  ro.traffic = opt.traffic;
  ro.hide_hazards = opt.hide_hazards;
  world::WorldRollout w(cfg, world::world_seed_of_token(token), ro);
  r.scenario = w.scenario();
  const int steps = (int)std::lround(opt.duration_s * 10.0);
  const int every = (int)std::lround(10.0 / opt.replan_hz);
  const bool images = agent.needs_images();
  SimState st = initial_sim_state(w.ego());
  States tracked;  // the tracker's states since the last replan (index 0 = the replan step)
  int replan_step = 0;
  auto record = [&](int plan_step) {
    r.trace.ego.push_back(st);
    r.trace.agents.push_back(w.agents_now());
    r.trace.lights.push_back(w.lights_now());
    r.trace.plan_step.push_back(plan_step);
  };
  for (int k = 0; k < steps; ++k) {
    if (k % every == 0) {
      scene::Scene s = w.observe(images || opt.keep_frames);  // replays show the cameras of every agent
      if (k == 0) {
        r.weather = s.weather;
        st = initial_sim_state(s.current());  // the scene's own (millimetre-snapped) start state
      }
      Plan plan;
      try {
        plan = agent.plan({&s, nullptr});
        check_plan(plan, 8, agent.name(), token);
      } catch (const std::exception& e) {
        r.failed = true;
        r.failure = e.what();
        r.failure_step = k;
        break;
      }
      // The plan is relative to the state the agent saw (the world's, float32 like NAVSIM's);
      // the tracker starts from the ego's true state.
      const std::vector<TimedPose> ref = reference_from_local(s.current(), plan, 0.5);
      tracked = simulate(st, ref);
      replan_step = k;
      PlanStep ps;
      ps.step = k;
      ps.plan = std::move(plan);
      if (opt.keep_frames) ps.cameras = s.cameras;
      r.plans.push_back(std::move(ps));
    }
    record(replan_step);
    st = tracked.at((size_t)(k - replan_step + 1));
    w.advance(ego_state_of(st, w.ego().time_us + 100000));
    r.steps = k + 1;
  }
  if (!r.failed) {
    record(replan_step);
    r.trace.expert = w.expert_run(steps);
    r.scores = score_rollout(r.trace, w.map(), w.route(), w.route_roadblock_ids());
  } else {
    r.scores.nuplan.score = 0;
    r.scores.b2d.driving_score = 0;
    r.scores.b2d.route_completion = 0;
    r.scores.b2d.penalty = 0;
    Infraction x;
    x.kind = "agent_failure", x.step = r.failure_step, x.t_s = 0.1 * r.failure_step, x.object = r.failure;
    x.plan_step = r.failure_step;
    if (!r.trace.ego.empty()) x.position = {r.trace.ego.back().x, r.trace.ego.back().y};
    r.scores.infractions.push_back(x);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

DriveSummary summarize_routes(const std::vector<RouteResult>& routes) {
  DriveSummary s;
  s.routes = (int)routes.size();
  double eff = 0;
  for (auto& r : routes) {
    s.failed += r.failed ? 1 : 0;
    s.cls += r.cls();
    s.driving_score += r.driving_score();
    s.success_rate += (!r.failed && r.scores.b2d.success) ? 100.0 : 0.0;
    s.route_completion += r.failed ? 0.0 : 100.0 * r.scores.b2d.route_completion;
    s.comfort += r.failed ? 0.0 : 100.0 * r.scores.b2d.comfort;
    if (!r.failed && r.scores.b2d.efficiency >= 0) eff += r.scores.b2d.efficiency, ++s.efficiency_routes;
    for (auto& x : r.scores.infractions) ++s.infractions[x.kind];
  }
  if (s.routes) {
    s.cls /= s.routes, s.driving_score /= s.routes, s.success_rate /= s.routes;
    s.route_completion /= s.routes, s.comfort /= s.routes;
  }
  s.efficiency = s.efficiency_routes ? eff / s.efficiency_routes : 0.0;
  return s;
}

}  // namespace prix::eval
