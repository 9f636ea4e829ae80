#include "prix/eval/runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/progress.h"
#include "prix/core/safe_name.h"
#include "prix/core/safetensors.h"
#include "prix/geom/se2.h"
#include "prix/scene/scene_json.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace prix::eval {

std::vector<geom::Pose2> expert_trajectory(const scene::Scene& s) {
  if (s.ego.size() < static_cast<size_t>(s.current_index) + 9)
    throw Error("scene " + s.token + ": expert agent needs 8 logged future frames");
  return s.future_trajectory(8);
}

std::vector<geom::Pose2> constant_velocity_trajectory(const scene::Scene& s) {
  const auto& e = s.current();
  double v = std::hypot(e.vx, e.vy);
  std::vector<geom::Pose2> out;
  for (int k = 0; k < 8; ++k) out.push_back({(k + 1) * 0.5 * v, 0.0, 0.0});
  return out;
}

std::vector<geom::Pose2> pdm_closed_trajectory(const SceneScorer& sc) {
  const auto& ego = sc.cache().ego.rear_axle;
  const double c = std::cos(ego.heading), s = std::sin(ego.heading);
  std::vector<geom::Pose2> out;
  for (int k = 1; k <= 8; ++k) {
    const auto& p = sc.cache().pdm_closed.at(k * 5);
    double dx = p.x - ego.x, dy = p.y - ego.y;
    out.push_back({c * dx + s * dy, -s * dx + c * dy, geom::wrap_angle(p.heading - ego.heading)});
  }
  return out;
}

AgentFn scoring_function(AgentPtr agent) {
  return [agent = std::move(agent)](const scene::Scene& s, const SceneScorer& sc) { return agent->plan({&s, &sc}); };
}

AgentFn planned_function(std::shared_ptr<const std::map<std::string, Plan>> plans, const std::string& agent_name) {
  return [plans = std::move(plans), agent_name](const scene::Scene& s, const SceneScorer&) {
    auto it = plans->find(s.token);
    if (it == plans->end()) throw Error(agent_name + ": no trajectory for scene " + s.token);
    return it->second;
  };
}

AgentFn split_scoring_function(const AgentPtr& agent, const scene::SceneSourcePtr& source, const std::string& split) {
  if (!agent->prefers_split()) return scoring_function(agent);
  return planned_function(std::make_shared<const std::map<std::string, Plan>>(agent->plan_split(source, split)), agent->name());
}

namespace {
std::vector<geom::Pose2> poses_from_values(const std::vector<double>& v, int64_t rows, const std::string& where) {
  std::vector<geom::Pose2> out;
  for (int64_t i = 0; i < rows; ++i) {
    geom::Pose2 p{v[i * 3], v[i * 3 + 1], v[i * 3 + 2]};
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.heading))
      throw Error(where + ": pose " + std::to_string(i) + " is not finite");
    out.push_back(p);
  }
  return out;
}
}  // namespace

std::map<std::string, std::vector<geom::Pose2>> read_trajectories_file(const std::string& path) {
  return parse_trajectories(read_file(path), path);
}

std::map<std::string, std::vector<geom::Pose2>> parse_trajectories(const std::string& bytes, const std::string& path) {
  std::map<std::string, std::vector<geom::Pose2>> out;
  std::string ext = fs::path(path).extension().string();
  if (ext == ".safetensors") {
    SafeTensors st = parse_safetensors(bytes, path);
    for (auto& [name, t] : st.tensors) {
      std::string where = path + ": scene " + name;
      if (t.shape.size() != 2 || t.shape[1] != 3 || t.shape[0] < 1)
        throw Error(where + ": trajectory must have shape [N, 3] (x, y, heading), got rank " +
                    std::to_string(t.shape.size()));
      std::vector<double> v(t.numel());
      if (t.dtype == DType::F32) {
        for (int64_t i = 0; i < t.numel(); ++i) {
          float f;
          std::memcpy(&f, t.bytes.data() + 4 * i, 4);
          v[i] = f;
        }
      } else if (t.dtype == DType::F64) {
        std::memcpy(v.data(), t.bytes.data(), 8 * t.numel());
      } else {
        throw Error(where + ": dtype must be F32 or F64, got " + dtype_name(t.dtype));
      }
      out[name] = poses_from_values(v, t.shape[0], where);
    }
    return out;
  }
  json j;
  // nlohmann keeps the last of two equal keys without a word: a token given twice means two
  // trajectories for one scene, so any repeated key is an error naming it.
  std::vector<std::set<std::string>> keys;
  std::string dup;
  json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    if (ev == json::parse_event_t::object_start) keys.emplace_back();
    else if (ev == json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    else if (ev == json::parse_event_t::key && !keys.empty() && !keys.back().insert(parsed.get<std::string>()).second && dup.empty())
      dup = parsed.get<std::string>();
    return true;
  };
  try {
    j = json::parse(bytes, cb);
  } catch (const json::exception& e) {
    throw FileError(path, std::string("invalid JSON: ") + e.what());
  }
  if (!dup.empty()) throw FileError(path, "token " + quote_for_message(dup) + " appears twice (which trajectory is meant?)");
  // The JSON `prix plan --data SPEC --scene TOKEN` writes: one scene's plan, poses as objects.
  if (j.is_object() && j.contains("poses") && j["poses"].is_array() && !j["poses"].empty() && j["poses"][0].is_object()) {
    if (!j.contains("scene") || !j["scene"].is_string())
      throw FileError(path, "a prix plan file made from --images names no scene: plan with --data SPEC --scene TOKEN to score it");
    json arr = json::array();
    for (auto& p : j["poses"]) {
      if (!p.is_object() || !p.contains("x") || !p.contains("y") || !p.contains("heading"))
        throw FileError(path, "every pose of a prix plan file needs x, y and heading");
      arr.push_back({p["x"], p["y"], p["heading"]});
    }
    json one = json::object();
    one[j["scene"].get<std::string>()] = arr;
    j = one;
  }
  if (j.contains("trajectories")) j = j["trajectories"];
  if (!j.is_object()) throw FileError(path, "expected an object {token: [[x, y, heading], ...]}");
  for (auto& [tok, arr] : j.items()) {
    std::string where = path + ": scene " + tok;
    if (arr.is_object() && arr.contains("poses")) arr = arr["poses"];
    if (!arr.is_array() || arr.empty()) throw Error(where + ": trajectory must be a non-empty list of [x, y, heading]");
    std::vector<double> v;
    for (auto& p : arr) {
      if (!p.is_array() || p.size() != 3) throw Error(where + ": every pose must be [x, y, heading] (shape [N, 3])");
      for (auto& x : p) {
        if (x.is_null()) {
          v.push_back(std::nan(""));
          continue;
        }
        if (!x.is_number()) throw Error(where + ": pose values must be numbers");
        v.push_back(x.get<double>());
      }
    }
    out[tok] = poses_from_values(v, static_cast<int64_t>(arr.size()), where);
  }
  return out;
}

namespace {
// EC of a scene that carries its previous frame (golden cases): the agent plans that frame too,
// both are scored, and the overlap of the two simulations decides EC (spec §2.3, §2.6).
void score_previous_frame(const scene::Scene& prev, const scene::Scene& cur, const AgentFn& agent, Traffic traffic,
                          ScoredTrajectory& st) {
  const double dt = static_cast<double>(cur.current().time_us - prev.current().time_us) / 1e6;
  if (!(dt > 0 && dt < 0.55)) throw Error("previous frame must start 0 < dt < 0.55 s before the scene (got " + std::to_string(dt) + " s)");
  SceneScorer ps(prev, ScorerVersion::V2_2, traffic);
  auto traj = agent(prev, ps);
  const double interval = prev.trajectory_interval_s > 0 ? prev.trajectory_interval_s : 0.5;
  ScoredTrajectory pt = ps.score(traj, interval);
  st.row.ec = extended_comfort(st.simulated, pt.simulated, dt).ec;
  st.row.score = epdms_final(st.row);
}
}  // namespace

std::vector<SceneResult> score_scenes(size_t count, const std::function<scene::Scene(size_t)>& load,
                                      const AgentFn& agent, const RunOptions& opt,
                                      const std::function<std::string(size_t)>& token_of) {
  std::vector<SceneResult> res(count);
  std::atomic<size_t> next{0};
  Progress prog("eval", static_cast<int64_t>(count), opt.progress);
  auto work = [&]() {
    for (;;) {
      size_t i = next.fetch_add(1);
      if (i >= count) break;
      auto t0 = std::chrono::steady_clock::now();
      SceneResult& r = res[i];
      try {
        if (token_of) r.token = token_of(i);
        scene::Scene s = load(i);
        r.token = s.token;
        r.name = s.scenario.empty() ? s.token : s.scenario;
        r.log_name = s.log_name;
        r.start_time_s = static_cast<double>(s.current().time_us) / 1e6;
        r.synthetic = s.token.size() == 17;
        auto tb = std::chrono::steady_clock::now();
        auto scorer = std::make_shared<SceneScorer>(s, opt.version, opt.traffic);
        auto traj = agent(s, *scorer);
        const double interval = s.trajectory_interval_s > 0 ? s.trajectory_interval_s : 0.5;
        const size_t want = (size_t)std::lround(4.0 / interval);  // NAVSIM's 4 s horizon
        if (traj.size() != want)
          throw Error("trajectory has " + std::to_string(traj.size()) + " poses, expected " + std::to_string(want) + " (4 s at " +
                      std::to_string(interval).substr(0, 4) + " s)");
        auto ts = std::chrono::steady_clock::now();
        ScoredTrajectory st = scorer->score(traj, interval);
        auto te = std::chrono::steady_clock::now();
        r.build_seconds = std::chrono::duration<double>(ts - tb).count();
        r.score_seconds = std::chrono::duration<double>(te - ts).count();
        if (opt.bench_repeats > 0) {
          // Perturbed copies (lateral and longitudinal offsets growing with time) so that every
          // scored trajectory is different; checksum keeps the work from being optimised away.
          double checksum = 0;
          auto b0 = std::chrono::steady_clock::now();
          for (int k = 0; k < opt.bench_repeats; ++k) {
            auto p = traj;
            double f = (k % 21 - 10) * 0.02;
            for (size_t j = 0; j < p.size(); ++j) {
              p[j].x *= 1.0 + 0.3 * f;
              p[j].y += f * (j + 1) * 0.25;
            }
            checksum += scorer->score(p, interval).row.score;
          }
          r.bench_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count();
          r.bench_count = opt.bench_repeats + (checksum < -1 ? 1 : 0);
        }
        if (opt.version == ScorerVersion::V2_2 && s.previous_frame) score_previous_frame(*s.previous_frame, s, agent, opt.traffic, st);
        r.row = st.row;
        r.pdm_row = st.pdm_row;
        const geom::Pose2& ego = s.current().rear_axle;
        r.start_position = {ego.x, ego.y};
        r.planned_endpoint = geom::to_global(ego, geom::Vec2{traj.back().x, traj.back().y});
        r.simulated = std::move(st.simulated);
        r.valid = true;
        r.scorer = scorer;
      } catch (const std::exception& e) {
        r.valid = false;
        r.error = e.what();
      }
      r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      prog.tick();
    }
  };
  int n = std::max(1, opt.threads);
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  prog.done();
  if (opt.version == ScorerVersion::V2_2) apply_one_stage_ec(res);
  return res;
}

void apply_one_stage_ec(std::vector<SceneResult>& results) {
  std::map<std::string, std::vector<SceneResult*>> logs;
  for (auto& r : results)
    if (r.valid && !r.synthetic && !r.log_name.empty()) logs[r.log_name].push_back(&r);
  for (auto& [log, v] : logs) {
    std::stable_sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->start_time_s < b->start_time_s; });
    for (size_t i = 1; i < v.size(); ++i) {
      if (!std::isnan(v[i]->row.ec)) continue;  // paired with its own carried previous frame
      double dt = v[i]->start_time_s - v[i - 1]->start_time_s;
      if (!(dt > 0 && dt <= 0.55) || v[i]->simulated.size() != kNumStates || v[i - 1]->simulated.size() != kNumStates)
        continue;
      v[i]->row.ec = extended_comfort(v[i]->simulated, v[i - 1]->simulated, dt).ec;
      v[i]->row.score = epdms_final(v[i]->row);
    }
  }
}

double two_stage_epdms(const std::vector<TwoStageEntry>& entries, const TwoStageInputs& in) {
  auto get = [](const std::map<std::string, double>& m, const std::string& k) {
    auto it = m.find(k);
    return it == m.end() ? std::nan("") : it->second;
  };
  auto group = [&](const std::string& anchor, const std::vector<std::string>& toks) {
    double s_anchor = get(in.score, anchor);
    auto ep = in.planned_endpoint.find(anchor);
    std::vector<double> w, s;
    for (auto& t : toks) {
      if (!in.score.count(t)) continue;
      s.push_back(in.score.at(t));
      auto sp = in.start_position.find(t);
      double d2 = (ep != in.planned_endpoint.end() && sp != in.start_position.end())
                      ? std::pow(ep->second.x - sp->second.x, 2) + std::pow(ep->second.y - sp->second.y, 2)
                      : std::nan("");
      w.push_back(std::exp(-d2 / (2 * 0.1)));
    }
    if (s.empty()) return std::nan("");
    double ws = 0;
    for (double x : w) ws += x;
    if (std::isnan(ws) || std::fabs(ws) <= 1e-8) w.assign(w.size(), 1.0 / w.size());
    double num = 0, den = 0;
    for (size_t i = 0; i < s.size(); ++i) num += w[i] * s[i], den += w[i];
    return s_anchor * (num / den);
  };
  double total = 0;
  int n = 0;
  for (auto& e : entries) {
    std::vector<std::string> now, prev;
    for (auto& [a, b] : e.followups) now.push_back(a), prev.push_back(b);
    double v = (group(e.orig, now) + group(e.prev, prev)) / 2.0;
    if (std::isnan(v)) continue;
    total += v;
    ++n;
  }
  return n ? total / n : std::nan("");
}

TwoStageSummary aggregate_two_stage(std::vector<SceneResult>& results, const std::vector<TwoStageEntry>& entries) {
  std::map<std::string, SceneResult*> by_token;
  for (auto& r : results) by_token[r.token] = &r;
  std::set<std::string> left_out;
  auto pair_ec = [&](const std::string& later, const std::string& earlier) {
    auto a = by_token.find(later), b = by_token.find(earlier);
    SceneResult* ra = a == by_token.end() ? nullptr : a->second;
    SceneResult* rb = b == by_token.end() ? nullptr : b->second;
    const bool ok = ra && rb && ra->valid && rb->valid && ra->simulated.size() == kNumStates && rb->simulated.size() == kNumStates;
    if (!ok) {
      left_out.insert(later), left_out.insert(earlier);
      return;
    }
    const double ec = extended_comfort(ra->simulated, rb->simulated, ra->start_time_s - rb->start_time_s).ec;
    for (SceneResult* r : {ra, rb}) r->row.ec = ec, r->row.score = epdms_final(r->row);
  };
  for (auto& e : entries) {
    pair_ec(e.orig, e.prev);
    for (auto& [now, prev] : e.followups) pair_ec(now, prev);
  }
  TwoStageInputs in;
  for (auto& r : results) {
    if (!r.valid || left_out.count(r.token)) continue;
    in.score[r.token] = r.row.score;
    if (r.synthetic) in.start_position[r.token] = r.start_position;
    else in.planned_endpoint[r.token] = r.planned_endpoint;
  }
  TwoStageSummary out;
  out.entries = static_cast<int>(entries.size());
  out.left_out_scenes = static_cast<int>(left_out.size());
  out.epdms = two_stage_epdms(entries, in);
  // The follow-up means alone: the same aggregation with every stage-1 (orig, prev) score set to 1.
  TwoStageInputs unit = in;
  for (auto& e : entries)
    for (auto* t : {&e.orig, &e.prev})
      if (auto it = unit.score.find(*t); it != unit.score.end()) it->second = 1.0;
  double s1 = 0, s2 = 0;
  int n1 = 0, n2 = 0;
  for (auto& e : entries) {
    const double g = two_stage_epdms({e}, unit), full = two_stage_epdms({e}, in);
    if (!std::isnan(full)) ++out.used;
    if (in.score.count(e.orig) && in.score.count(e.prev)) s1 += (in.score[e.orig] + in.score[e.prev]) / 2, ++n1;
    if (!std::isnan(g)) s2 += g, ++n2;
  }
  if (n1) out.stage1 = s1 / n1;
  if (n2) out.stage2 = s2 / n2;
  return out;
}

namespace {
const char* kCorner[5] = {"front-left", "rear-left", "rear-right", "front-right", "centre"};
const char* kComfort[6] = {"lon_accel", "lat_accel", "jerk_magnitude", "lon_jerk", "yaw_accel", "yaw_rate"};

std::string reasons(const MetricRow& r, bool v2) {
  std::vector<std::string> out;
  auto step = [](int s) { return "step " + std::to_string(s) + " (" + std::to_string(s * 0.1).substr(0, 3) + " s)"; };
  if (r.nc < 1.0)
    out.push_back("NC=" + std::to_string(r.nc).substr(0, 3) + ": at-fault " + r.collision_kind + " collision with " +
                  r.collision_token + " at " + step(r.collision_step));
  if (r.dac == 0.0)
    out.push_back(std::string("DAC=0: ") + kCorner[std::max(0, r.dac_corner)] + " corner off the drivable area at " +
                  step(r.dac_step));
  if (r.ddc < 1.0 && (v2 || r.ddc == 0.0))
    out.push_back("DDC=" + std::to_string(r.ddc).substr(0, 3) + ": " + std::to_string(r.ddc_max_m).substr(0, 4) +
                  " m against traffic within 1 s, up to " + step(r.ddc_step));
  if (r.ttc == 0.0) out.push_back("TTC=0: " + r.ttc_token + " within 0.9 s projection at " + step(r.ttc_step));
  if (r.ep == 0.0) out.push_back("EP=0: no progress along the route (or a multiplier is 0)");
  if (!v2 && r.c == 0.0) {
    std::string s = "C=0:";
    for (int i = 0; i < 6; ++i)
      if (!r.comfort_checks[i]) s += std::string(" ") + kComfort[i];
    out.push_back(s);
  }
  if (v2) {
    if (r.tlc == 0.0) out.push_back("TLC=0: ran red light " + r.tlc_token + " at " + step(r.tlc_step));
    if (r.lk == 0.0) out.push_back("LK=0: > 0.5 m off the centreline for 2 s, at " + step(r.lk_step));
    if (r.hc == 0.0) {
      std::string s = "HC=0:";
      for (int i = 0; i < 6; ++i)
        if (!r.comfort_checks[i]) s += std::string(" ") + kComfort[i];
      out.push_back(s);
    }
    if (r.ec == 0.0) out.push_back("EC=0: plan inconsistent with the previous frame's plan");
  }
  std::string j;
  for (auto& s : out) j += (j.empty() ? "" : "; ") + s;
  return j;
}

std::string csv_escape(const std::string& s) {
  std::string o = "\"";
  for (char c : s) o += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}
std::string num(double v) {
  if (std::isnan(v)) return "";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}
}  // namespace


ScoreSummary summarize(const std::vector<SceneResult>& results, ScorerVersion version) {
  const auto& cols = metric_names(version);
  std::map<std::string, double> sum;
  std::map<std::string, int> cnt;
  double score_sum = 0;
  ScoreSummary out;
  for (auto& r : results) {
    out.scene_cpu_s += r.seconds;
    if (!r.valid) continue;
    ++out.valid;
    score_sum += r.row.score;
    for (auto& c : cols) {
      double v = metric_value(r.row, c);
      if (std::isnan(v)) continue;
      sum[c] += v;
      cnt[c]++;
    }
  }
  out.invalid = static_cast<int>(results.size()) - out.valid;
  if (out.valid) out.score = score_sum / out.valid;
  for (auto& c : cols) out.metrics.emplace_back(c, cnt[c] ? sum[c] / cnt[c] : std::nan(""));
  return out;
}

double ScoreSummary::metric(const std::string& name) const {
  for (auto& [k, v] : metrics)
    if (k == name) return v;
  return std::nan("");
}

namespace {
// summary.json of a NAVSIM run: the score, its metrics, the scene counts and the timing.
json navsim_summary_json(const std::vector<SceneResult>& results, const RunOptions& opt, const ScoreSummary& sum,
                         const std::map<std::string, std::string>& extra, double wall_s) {
  const bool v2 = opt.version == ScorerVersion::V2_2;
  const std::string score_name = v2 ? "EPDMS" : "PDMS";
  json s;
  s["scorer_version"] = v2 ? "navsim-v2.2" : "navsim-v1.1";
  s["metric"] = v2 ? "epdms" : "pdms";
  if (v2) s["traffic"] = opt.traffic == Traffic::Reactive ? "reactive (NAVSIM v2.2 IDM agents)" : "non-reactive (log replay)";
  s["scenes"] = results.size();
  s["valid_scenes"] = sum.valid;
  s["invalid_scenes"] = static_cast<int>(results.size()) - sum.valid;
  s["score"] = sum.score;
  s[score_name] = s["score"];
  s[score_name + "_100"] = 100.0 * sum.score;
  for (auto& [c, v] : sum.metrics) s["metrics"][c] = v;
  s["aggregation"] = "mean of per-scene scores over valid scenes; sub-metrics are means of per-scene values";
  s["timing"]["wall_s"] = wall_s;
  s["timing"]["scene_cpu_s"] = sum.scene_cpu_s;
  s["timing"]["threads"] = opt.threads;
  s["timing"]["scenes_per_s"] = wall_s > 0 ? results.size() / wall_s : 0.0;
  double build = 0, score = 0, bench = 0;
  int nb = 0;
  for (auto& r : results) build += r.build_seconds, score += r.score_seconds, bench += r.bench_seconds, nb += r.bench_count;
  s["timing"]["scene_setup_cpu_s"] = build;  // metric cache + PDM-Closed per scene
  s["timing"]["trajectory_scoring_cpu_s"] = score;
  if (sum.valid > 0 && score > 0) s["timing"]["trajectories_per_s_per_core"] = sum.valid / score;
  if (nb > 0) {
    s["timing"]["bench_trajectories"] = nb;
    s["timing"]["bench_cpu_s"] = bench;
    s["timing"]["bench_trajectories_per_s_per_core"] = nb / bench;
  }
  for (auto& [k, v] : extra) s[k] = v;
  return s;
}

// scenes.csv: a row per scene, its metrics, score, PDM-Closed's score, raw progress and reasons.
std::string navsim_scenes_csv(const std::vector<SceneResult>& results, ScorerVersion version) {
  const bool v2 = version == ScorerVersion::V2_2;
  const auto& cols = metric_names(version);
  const std::string score_name = v2 ? "EPDMS" : "PDMS";
  std::ostringstream csv;
  csv << "token,name,valid";
  for (auto& c : cols) csv << "," << c;
  csv << "," << score_name << ",pdm_closed_" << score_name << ",ep_raw_m,reasons\n";
  for (auto& r : results) {
    csv << csv_escape(r.token) << "," << csv_escape(r.name) << "," << (r.valid ? 1 : 0);
    for (auto& c : cols) csv << "," << (r.valid ? num(metric_value(r.row, c)) : "");
    csv << "," << (r.valid ? num(r.row.score) : "") << "," << (r.valid ? num(r.pdm_row.score) : "") << ","
        << (r.valid ? num(r.row.progress_raw) : "") << "," << csv_escape(r.valid ? reasons(r.row, v2) : "invalid: " + r.error)
        << "\n";
  }
  return csv.str();
}

// summary.md's worst scenes, each with its picture (drawn into dir) or the reason it has none.
std::string worst_scenes_markdown(const std::string& dir, const std::vector<SceneResult>& results, const RunOptions& opt) {
  const bool v2 = opt.version == ScorerVersion::V2_2;
  std::vector<const SceneResult*> order;
  for (auto& r : results)
    if (r.valid) order.push_back(&r);
  std::stable_sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->row.score < b->row.score; });
  if (order.empty() || opt.worst_pngs <= 0) return "";
  std::ostringstream md;
  md << "\n## Worst scenes\n\n";
  for (int i = 0; i < opt.worst_pngs && i < static_cast<int>(order.size()); ++i) {
    const SceneResult& r = *order[i];
    std::string file = "worst_" + std::to_string(i + 1) + ".png";
    // A picture that could not be drawn or written is said, here and in summary.md, never
    // linked as if it were there.
    std::string no_picture = r.scorer ? "" : "the scene's scorer was not kept";
    if (r.scorer) {
      try {
        draw_scene_png(dir + "/" + file, *r.scorer, r);
      } catch (const std::exception& e) {
        no_picture = e.what();
        std::fprintf(stderr, "prix eval: %s/%s not written: %s\n", dir.c_str(), file.c_str(), e.what());
      }
    }
    md << i + 1 << ". `" << r.name << "` score " << num(r.row.score) << " — " << reasons(r.row, v2);
    if (no_picture.empty()) md << " ![](" << file << ")\n";
    else md << " (no picture: " << no_picture << ")\n";
  }
  return md.str();
}
}  // namespace

void write_navsim_report(const std::string& dir, const std::vector<SceneResult>& results, const RunOptions& opt,
                         const std::map<std::string, std::string>& extra, double wall_s) {
  make_dirs(dir);
  const bool v2 = opt.version == ScorerVersion::V2_2;
  const auto& cols = metric_names(opt.version);
  const ScoreSummary sum = summarize(results, opt.version);
  const std::string score_name = v2 ? "EPDMS" : "PDMS";
  const json s = navsim_summary_json(results, opt, sum, extra, wall_s);
  write_file_atomic(dir + "/summary.json", s.dump(1) + "\n");
  write_file_atomic(dir + "/scenes.csv", navsim_scenes_csv(results, opt.version));
  std::ostringstream md;
  md << "# " << score_name << " (" << s["scorer_version"].get<std::string>() << ")\n\n";
  for (auto& [k, v] : extra) md << "- " << k << ": " << v << "\n";
  md << "- scenes: " << results.size() << " (" << sum.valid << " valid)\n\n";
  md << "| " << score_name;
  for (auto& c : cols) md << " | " << c;
  md << " |\n|---";
  for (size_t i = 0; i < cols.size(); ++i) md << "|---";
  md << "|\n| " << (sum.valid ? num(100.0 * sum.score) : "n/a");
  for (auto& [c, v] : sum.metrics) md << " | " << (std::isnan(v) ? "n/a" : num(100.0 * v));
  md << " |\n\nValues on the 0-100 scale (mean of per-scene values).\n";
  md << worst_scenes_markdown(dir, results, opt);
  write_file_atomic(dir + "/summary.md", md.str());
}

namespace {
// One nuScenes summary (SparseDrive convention) as JSON: per horizon, per step, cumulative.
json nusc_summary_json(const NuscSummary& s) {
  json j;
  j["evaluated_samples"] = s.evaluated_samples;
  auto put = [&](const char* key, double a, double b, double c, double d, const std::array<double, 6>& ps,
                 const std::array<double, 6>& cu) {
    if (s.evaluated_samples == 0) {
      j[key] = {{"1s", nullptr}, {"2s", nullptr}, {"3s", nullptr}, {"avg", nullptr}};
      return;
    }
    j[key] = {{"1s", a}, {"2s", b}, {"3s", c}, {"avg", d}, {"per_step", ps}, {"cumulative", cu}};
  };
  put("L2_m", s.l2_1s, s.l2_2s, s.l2_3s, s.l2_avg, s.l2_per_step, s.l2_cumulative);
  put("col_pct", s.col_1s, s.col_2s, s.col_3s, s.col_avg, s.col_per_step, s.col_cumulative);
  put("gt_col_pct", s.gt_col_1s, s.gt_col_2s, s.gt_col_3s, s.gt_col_avg, s.gt_col_per_step, s.gt_col_cumulative);
  if (s.evaluated_samples > 0) {
    // "at time t" (UniAD style) values, labelled separately.
    j["at_time"] = {{"L2_m", {{"1s", s.l2_per_step[1]}, {"2s", s.l2_per_step[3]}, {"3s", s.l2_per_step[5]}}},
                    {"col_pct", {{"1s", s.col_per_step[1]}, {"2s", s.col_per_step[3]}, {"3s", s.col_per_step[5]}}}};
  }
  return j;
}

// One occupancy-grid convention (VAD, ST-P3) summary as JSON.
json nusc_grid_json(const NuscGridSummary& g) {
  json j;
  j["evaluated_samples"] = g.evaluated_samples;
  if (!g.evaluated_samples) {
    for (const char* k : {"L2_m", "col_pct", "center_col_pct"})
      j[k] = {{"1s", nullptr}, {"2s", nullptr}, {"3s", nullptr}, {"avg", nullptr}};
    return j;
  }
  j["L2_m"] = {{"1s", g.l2_1s}, {"2s", g.l2_2s}, {"3s", g.l2_3s}, {"avg", g.l2_avg}};
  j["col_pct"] = {{"1s", g.col_1s}, {"2s", g.col_2s}, {"3s", g.col_3s}, {"avg", g.col_avg}};
  j["center_col_pct"] = {{"1s", g.center_col_1s}, {"2s", g.center_col_2s}, {"3s", g.center_col_3s}, {"avg", g.center_col_avg}};
  return j;
}
}  // namespace

void write_nuscenes_report(const std::string& dir, const std::vector<NuscCase>& cases) {
  make_dirs(dir);
  std::vector<NuscSample> samples;
  json per;
  for (auto& c : cases) {
    NuscSample s = sparsedrive_sample(c);
    samples.push_back(s);
    per[c.name]["sparsedrive"] = nusc_summary_json(summarize({s}));
  }
  std::vector<NuscGridSample> vads, stps;
  for (auto& c : cases) {
    vads.push_back(vad_sample(c));
    stps.push_back(stp3_sample(c));
    per[c.name]["vad"] = nusc_grid_json(summarize_grid({vads.back()}));
    per[c.name]["vad"]["agents_after_filters"] = vads.back().agents;
    per[c.name]["stp3"] = nusc_grid_json(summarize_grid({stps.back()}));
  }
  NuscGridSummary vagg = summarize_grid(vads), sagg = summarize_grid(stps);
  NuscSummary agg = summarize(samples);
  json out;
  out["format"] = "nuscenes-plan-result/1";
  out["conventions"]["sparsedrive"]["label"] =
      "SparseDrive released planning_eval.py: rotated ego box vs every annotated box with lidar points, averaged up to t";
  out["cases"] = per;
  out["aggregate"]["sparsedrive"] = nusc_summary_json(agg);
  out["nuscenes"]["sparsedrive"] = nusc_summary_json(agg);
  out["conventions"]["vad"]["label"] = "VAD metric_stp3.py: 0.5 m occupancy grid of current-frame agents moved along their GT futures, axis-aligned ego";
  out["conventions"]["stp3"]["label"] = "ST-P3 stp3/metrics.py: 0.5 m occupancy grid of vehicle/human instances seen in the past frames";
  out["aggregate"]["vad"] = nusc_grid_json(vagg);
  out["aggregate"]["stp3"] = nusc_grid_json(sagg);
  out["nuscenes"]["vad"] = nusc_grid_json(vagg);
  out["nuscenes"]["stp3"] = nusc_grid_json(sagg);
  write_file_atomic(dir + "/summary.json", out.dump(1) + "\n");
  std::ostringstream csv;
  csv << "case,evaluated,L2_1s,L2_2s,L2_3s,L2_avg,col_1s,col_2s,col_3s,col_avg\n";
  for (size_t i = 0; i < cases.size(); ++i) {
    NuscSummary s = summarize({samples[i]});
    csv << csv_escape(cases[i].name) << "," << s.evaluated_samples << "," << num(s.l2_1s) << "," << num(s.l2_2s) << ","
        << num(s.l2_3s) << "," << num(s.l2_avg) << "," << num(s.col_1s) << "," << num(s.col_2s) << "," << num(s.col_3s)
        << "," << num(s.col_avg) << "\n";
  }
  write_file_atomic(dir + "/scenes.csv", csv.str());
  std::ostringstream md;
  md << "# nuScenes open-loop planning (averaged up to t)\n\n| convention | L2 1s | 2s | 3s | avg | Col% 1s | 2s | 3s | avg |\n"
     << "|---|---|---|---|---|---|---|---|---|\n| sparsedrive (box overlap) | " << num(agg.l2_1s) << " | " << num(agg.l2_2s)
     << " | " << num(agg.l2_3s) << " | " << num(agg.l2_avg) << " | " << num(agg.col_1s) << " | " << num(agg.col_2s)
     << " | " << num(agg.col_3s) << " | " << num(agg.col_avg) << " |\n";
  for (auto& [name, g] : {std::pair<const char*, NuscGridSummary>{"vad (occupancy grid)", vagg}, {"stp3 (occupancy grid)", sagg}})
    md << "| " << name << " | " << num(g.l2_1s) << " | " << num(g.l2_2s) << " | " << num(g.l2_3s) << " | " << num(g.l2_avg)
       << " | " << num(g.col_1s) << " | " << num(g.col_2s) << " | " << num(g.col_3s) << " | " << num(g.col_avg) << " |\n";
  md << "\n" << agg.evaluated_samples
     << " evaluated samples of " << cases.size() << ".\n";
  write_file_atomic(dir + "/summary.md", md.str());
}

void draw_scene_png(const std::string& path, const SceneScorer& sc, const SceneResult& r) {
  const int W = 800;
  const auto& c = sc.cache();
  double cx = c.initial.x, cy = c.initial.y, ext = 30.0;
  if (!r.simulated.empty()) {
    double minx = c.initial.x, maxx = minx, miny = c.initial.y, maxy = miny;
    for (auto& s : r.simulated) {
      minx = std::min(minx, s.x), maxx = std::max(maxx, s.x), miny = std::min(miny, s.y), maxy = std::max(maxy, s.y);
    }
    cx = (minx + maxx) / 2, cy = (miny + maxy) / 2;
    ext = std::max(30.0, std::max(maxx - minx, maxy - miny) / 2 + 15.0);
  }
  const double ppm = (W / 2.0) / ext;
  cv::Mat img(W, W, CV_8UC3, cv::Scalar(40, 40, 40));
  auto P = [&](double x, double y) {
    return cv::Point(static_cast<int>(std::lround((x - cx) * ppm + W / 2)), static_cast<int>(std::lround(W / 2 - (y - cy) * ppm)));
  };
  auto poly = [&](const std::vector<geom::Vec2>& ring, cv::Scalar col, bool fill, int th = 1) {
    std::vector<cv::Point> pts;
    for (auto& v : ring) pts.push_back(P(v.x, v.y));
    if (pts.size() < 2) return;
    if (fill)
      cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, col, cv::LINE_AA);
    else
      cv::polylines(img, std::vector<std::vector<cv::Point>>{pts}, true, col, th, cv::LINE_AA);
  };
  for (auto& p : c.drivable.polygons)
    if (p.layer == MapLayer::Roadblock || p.layer == MapLayer::Intersection || p.layer == MapLayer::Carpark)
      poly(p.ring, p.layer == MapLayer::Carpark ? cv::Scalar(90, 80, 70) : cv::Scalar(85, 85, 85), true);
  for (auto& p : c.drivable.polygons)
    if (p.layer == MapLayer::Lane || p.layer == MapLayer::LaneConnector) poly(p.ring, cv::Scalar(120, 120, 120), false);
  for (size_t i = 1; i < c.centerline.states.size(); ++i)
    cv::line(img, P(c.centerline.states[i - 1].x, c.centerline.states[i - 1].y), P(c.centerline.states[i].x, c.centerline.states[i].y),
             cv::Scalar(0, 200, 255), 1, cv::LINE_AA);
  int focus = r.row.collision_step >= 0 ? r.row.collision_step : (r.row.ttc_step >= 0 ? r.row.ttc_step : (r.row.dac_step >= 0 ? r.row.dac_step : 0));
  if (focus < c.observation.num_steps())
    for (auto& o : c.observation.at(focus))
      poly(o.ring, o.red_light ? cv::Scalar(0, 0, 200) : (scene::is_static_type(o.type) ? cv::Scalar(0, 165, 255) : cv::Scalar(255, 150, 50)),
           !o.red_light, 2);
  for (size_t t = 0; t < sc.pdm_states().size(); t += 5) {
    auto e = ego_coords(sc.pdm_states()[t].x, sc.pdm_states()[t].y, sc.pdm_states()[t].heading);
    poly({e.c[0], e.c[1], e.c[2], e.c[3]}, cv::Scalar(200, 200, 0), false);
  }
  for (size_t t = 0; t < r.simulated.size(); ++t) {
    bool bad = (t < r.row.off_road.size() && r.row.off_road[t]) || (t < r.row.collided.size() && r.row.collided[t]);
    if (t % 5 != 0 && !bad && static_cast<int>(t) != focus) continue;
    auto e = ego_coords(r.simulated[t].x, r.simulated[t].y, r.simulated[t].heading);
    poly({e.c[0], e.c[1], e.c[2], e.c[3]}, bad || static_cast<int>(t) == focus ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 220, 0), false, 2);
  }
  char label[256];
  std::snprintf(label, sizeof label, "%s  score %.3f  NC %.1f DAC %.0f TTC %.0f EP %.2f", r.name.c_str(), r.row.score, r.row.nc,
                r.row.dac, r.row.ttc, r.row.ep);
  cv::putText(img, label, cv::Point(10, 24), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  cv::putText(img, "green: simulated ego (0.5 s), red: infraction step, cyan: PDM-Closed, yellow: centreline",
              cv::Point(10, W - 12), cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(220, 220, 220), 1, cv::LINE_AA);
  write_file_atomic(path, encode_png(img.data, img.cols, img.rows, img.channels(), img.step[0], path));
}


}  // namespace prix::eval
