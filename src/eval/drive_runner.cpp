#include "prix/eval/drive_runner.h"

#include <atomic>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/config.h"
#include "prix/core/error.h"
#include "prix/core/progress.h"

namespace prix::eval {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

ordered_json nuplan_json(const NuplanScores& n) {
  return {{"score", n.score},
          {"no_at_fault_collisions", n.no_at_fault_collisions},
          {"drivable_area_compliance", n.drivable_area_compliance},
          {"driving_direction_compliance", n.driving_direction_compliance},
          {"making_progress", n.making_progress},
          {"progress", n.progress},
          {"time_to_collision", n.time_to_collision},
          {"speed_limit", n.speed_limit},
          {"comfort", n.comfort},
          {"ego_progress_m", n.ego_progress_m},
          {"expert_progress_m", n.expert_progress_m},
          {"min_ttc_s", n.min_ttc_s}};
}

ordered_json b2d_json(const Bench2DriveScores& b) {
  return {{"driving_score", b.driving_score}, {"route_completion", b.route_completion}, {"penalty", b.penalty},
          {"success", b.success},             {"efficiency", b.efficiency},             {"comfort", b.comfort},
          {"route_end_step", b.route_end_step}};
}

template <class T>
void take(const ordered_json& j, const char* k, T& out) {
  if (!j.contains(k)) throw Error(std::string("missing field '") + k + "'");
  out = j.at(k).get<T>();
}

std::string fmt(double v, int digits = 6) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

std::string csv_field(std::string s) {
  for (auto& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

}  // namespace

std::string drive_agent_folder(const std::string& name) {
  std::string f;
  for (char c : name) f += (std::isalnum((unsigned char)c) || c == '.' || c == '_' || c == '-') ? c : '_';
  while (!f.empty() && f[0] == '.') f[0] = '_';
  if (f.empty()) f = "agent";
  return f.substr(0, 200);
}

std::string route_to_json(const RouteResult& r) {
  ordered_json j;
  j["format"] = "prix-drive-route/1";
  j["token"] = r.token;
  j["scenario"] = r.scenario;
  j["weather"] = r.weather;
  j["failed"] = r.failed;
  j["failure"] = r.failure;
  j["failure_step"] = r.failure_step;
  j["steps"] = r.steps;
  j["nuplan"] = nuplan_json(r.scores.nuplan);
  j["bench2drive"] = b2d_json(r.scores.b2d);
  j["infractions"] = ordered_json::array();
  for (auto& x : r.scores.infractions)
    j["infractions"].push_back({{"kind", x.kind},         {"step", x.step},         {"t_s", x.t_s},
                                {"x", x.position.x},      {"y", x.position.y},      {"object", x.object},
                                {"at_fault", x.at_fault}, {"plan_step", x.plan_step}});
  j["ego"] = ordered_json::array();
  for (auto& s : r.trace.ego) j["ego"].push_back({s.x, s.y, s.heading, std::hypot(s.vx, s.vy)});
  j["plans"] = ordered_json::array();
  for (auto& p : r.plans) {
    ordered_json poses = ordered_json::array();
    for (auto& q : p.plan) poses.push_back({q.x, q.y, q.heading});
    j["plans"].push_back({{"step", p.step}, {"poses", poses}});
  }
  return j.dump() + "\n";
}

RouteResult route_from_json(const std::string& text, const std::string& source) {
  RouteResult r;
  try {
    const auto j = ordered_json::parse(text);
    if (j.value("format", "") != "prix-drive-route/1") throw Error("not a prix-drive-route/1 file");
    take(j, "token", r.token), take(j, "scenario", r.scenario), take(j, "weather", r.weather);
    take(j, "failed", r.failed), take(j, "failure", r.failure), take(j, "failure_step", r.failure_step);
    take(j, "steps", r.steps);
    const auto& n = j.at("nuplan");
    auto& np = r.scores.nuplan;
    take(n, "score", np.score), take(n, "no_at_fault_collisions", np.no_at_fault_collisions);
    take(n, "drivable_area_compliance", np.drivable_area_compliance);
    take(n, "driving_direction_compliance", np.driving_direction_compliance);
    take(n, "making_progress", np.making_progress), take(n, "progress", np.progress);
    take(n, "time_to_collision", np.time_to_collision), take(n, "speed_limit", np.speed_limit);
    take(n, "comfort", np.comfort), take(n, "ego_progress_m", np.ego_progress_m);
    take(n, "expert_progress_m", np.expert_progress_m), take(n, "min_ttc_s", np.min_ttc_s);
    const auto& b = j.at("bench2drive");
    auto& bd = r.scores.b2d;
    take(b, "driving_score", bd.driving_score), take(b, "route_completion", bd.route_completion);
    take(b, "penalty", bd.penalty), take(b, "success", bd.success), take(b, "efficiency", bd.efficiency);
    take(b, "comfort", bd.comfort), take(b, "route_end_step", bd.route_end_step);
    for (auto& x : j.at("infractions")) {
      Infraction i;
      take(x, "kind", i.kind), take(x, "step", i.step), take(x, "t_s", i.t_s);
      take(x, "x", i.position.x), take(x, "y", i.position.y), take(x, "object", i.object);
      take(x, "at_fault", i.at_fault), take(x, "plan_step", i.plan_step);
      r.scores.infractions.push_back(i);
    }
    for (auto& e : j.at("ego")) {
      SimState s;
      s.x = e.at(0), s.y = e.at(1), s.heading = e.at(2), s.vx = e.at(3);
      r.trace.ego.push_back(s);
    }
    for (auto& p : j.at("plans")) {
      PlanStep ps;
      take(p, "step", ps.step);
      for (auto& q : p.at("poses")) ps.plan.push_back({q.at(0).get<double>(), q.at(1).get<double>(), q.at(2).get<double>()});
      r.plans.push_back(std::move(ps));
    }
  } catch (const nlohmann::json::exception& e) {
    throw FileError(source, std::string("corrupt route file: ") + e.what());
  } catch (const Error& e) {
    throw FileError(source, e.what());
  }
  return r;
}

std::vector<RouteResult> drive_split(const world::WorldConfig& cfg, const std::vector<std::string>& tokens, Agent& agent,
                                     const DriveRunOptions& o) {
  check_drive_options(o.drive);
  std::vector<RouteResult> out(tokens.size());
  if (!o.routes_dir.empty()) make_dirs(o.routes_dir);
  std::atomic<size_t> next{0};
  std::mutex err_mutex;
  std::string first_error;
  Progress bar("drive " + agent.name(), (int64_t)tokens.size(), o.progress);
  auto work = [&] {
    for (;;) {
      const size_t i = next.fetch_add(1);
      if (i >= tokens.size()) return;
      try {
        const std::string file = o.routes_dir.empty() ? "" : o.routes_dir + "/" + tokens[i] + ".json";
        if (o.resume && !file.empty() && fs::exists(file)) {
          out[i] = route_from_json(read_file(file), file);
        } else {
          out[i] = drive_route(cfg, tokens[i], agent, o.drive);
          if (!file.empty()) write_file_atomic(file, route_to_json(out[i]));
        }
      } catch (const std::exception& e) {  // the world itself failed (not the agent): the run stops
        std::lock_guard<std::mutex> lock(err_mutex);
        if (first_error.empty()) first_error = "scene " + tokens[i] + ": " + e.what();
        next = tokens.size();
      }
      bar.tick();
    }
  };
  const int n = agent.thread_safe() ? std::max(1, std::min<int>(o.threads, (int)tokens.size())) : 1;
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  bar.done();
  if (!first_error.empty()) throw Error(first_error);
  return out;
}

world::WorldConfig world_config_of_dataset(const std::string& dir) {
  const std::string path = dir + "/manifest.json";
  if (!fs::exists(path))
    throw FileError(path, "not found: prix drive runs the synthetic world itself, so --data must be a world dataset (world:DIR)");
  ordered_json j;
  try {
    j = ordered_json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw FileError(path, std::string("invalid JSON: ") + e.what());
  }
  if (j.value("format", "") != "prix-world-dataset" || !j.contains("config_yaml") || !j["config_yaml"].is_string())
    throw FileError(path, "not a prix world dataset manifest (format prix-world-dataset with config_yaml)");
  ConfigReader r = ConfigReader::from_string(j["config_yaml"].get<std::string>(), path + ": config_yaml");
  return world::world_config_from(r);
}

ordered_json drive_summary_json(const DriveSummary& s) {
  ordered_json j;
  j["cls"] = s.cls;
  j["driving_score"] = s.driving_score;
  j["success_rate"] = s.success_rate;
  j["efficiency"] = s.efficiency;
  j["comfort"] = s.comfort;
  j["route_completion"] = s.route_completion;
  j["infractions"] = ordered_json::object();
  for (auto& [k, v] : s.infractions) j["infractions"][k] = v;
  j["scenes"] = s.routes;
  j["failed"] = s.failed;
  j["efficiency_scenes"] = s.efficiency_routes;
  return j;
}

void write_drive_outputs(const std::string& dir, const std::vector<std::pair<std::string, std::vector<RouteResult>>>& agents,
                         const DriveMeta& meta) {
  make_dirs(dir);
  ordered_json summary;
  summary["format"] = "prix-drive/1";
  summary["data"] = meta.data;
  summary["split"] = meta.split;
  summary["traffic"] = world::traffic_mode_name(meta.drive.traffic);
  summary["metric"] = meta.drive.traffic == world::TrafficMode::Reactive ? "CLS-R" : "CLS-NR";
  summary["duration_s"] = meta.drive.duration_s;
  summary["replan_hz"] = meta.drive.replan_hz;
  summary["hide_hazards"] = meta.drive.hide_hazards;
  summary["agents"] = ordered_json::object();
  std::string csv =
      "agent,token,scenario,weather,status,cls,no_at_fault_collisions,drivable_area_compliance,driving_direction_compliance,"
      "making_progress,progress,time_to_collision,speed_limit,comfort,driving_score,route_completion,penalty,success,"
      "efficiency,b2d_comfort,infractions,first_infraction,failure\n";
  std::string inf_csv = "agent,token,kind,t_s,x,y,object,at_fault,plan_step\n";
  for (auto& [name, routes] : agents) {
    summary["agents"][name] = drive_summary_json(summarize_routes(routes));
    for (auto& r : routes) {
      const auto& n = r.scores.nuplan;
      const auto& b = r.scores.b2d;
      std::string first;
      if (!r.scores.infractions.empty()) {
        const auto& x = r.scores.infractions.front();
        first = x.kind + " at " + fmt(x.t_s, 1) + " s (" + x.object + ")";
      }
      csv += csv_field(name) + "," + csv_field(r.token) + "," + csv_field(r.scenario) + "," + csv_field(r.weather) + "," +
             (r.failed ? "failed" : "ok") + "," + fmt(r.cls(), 4) + "," + fmt(n.no_at_fault_collisions, 2) + "," +
             fmt(n.drivable_area_compliance, 2) + "," + fmt(n.driving_direction_compliance, 2) + "," +
             fmt(n.making_progress, 2) + "," + fmt(n.progress, 6) + "," + fmt(n.time_to_collision, 2) + "," +
             fmt(n.speed_limit, 6) + "," + fmt(n.comfort, 2) + "," + fmt(r.driving_score(), 4) + "," +
             fmt(100 * b.route_completion, 4) + "," + fmt(b.penalty, 6) + "," + (b.success && !r.failed ? "1" : "0") + "," +
             fmt(b.efficiency, 4) + "," + fmt(100 * b.comfort, 4) + "," + std::to_string(r.scores.infractions.size()) + "," +
             csv_field(first) + "," + csv_field(r.failure) + "\n";
      for (auto& x : r.scores.infractions)
        inf_csv += csv_field(name) + "," + csv_field(r.token) + "," + x.kind + "," + fmt(x.t_s, 1) + "," + fmt(x.position.x, 3) +
                   "," + fmt(x.position.y, 3) + "," + csv_field(x.object) + "," + (x.at_fault ? "1" : "0") + "," +
                   std::to_string(x.plan_step) + "\n";
    }
  }
  write_file_atomic(dir + "/routes.csv", csv);
  write_file_atomic(dir + "/infractions.csv", inf_csv);
  write_file_atomic(dir + "/summary.json", summary.dump(2) + "\n");
}

}  // namespace prix::eval
