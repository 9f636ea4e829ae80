#include "prix/eval/nuscenes_scene.h"

#include <cmath>
#include <map>

#include "prix/core/error.h"

namespace prix::eval {

namespace {
void need_lidar(const scene::Scene& s) {
  if (!s.has_lidar || s.lidar_future.size() != 6)
    throw Error("scene " + s.token + ": no LIDAR_TOP metric frame with 6 future steps (not a nuScenes scene?)");
}
}  // namespace

std::vector<geom::Vec2> plan_in_lidar_frame(const scene::Scene& s, const std::vector<geom::Pose2>& plan) {
  need_lidar(s);
  if (plan.size() < 6) throw Error("scene " + s.token + ": the plan has " + std::to_string(plan.size()) + " poses, the nuScenes metrics need 6 (3 s at 0.5 s)");
  const scene::Rigid3 e2l = s.lidar_to_ego.inverse();
  const double* m = s.lidar_to_ego.translation;
  std::vector<geom::Vec2> out;
  for (int t = 0; t < 6; ++t) {
    const auto& p = plan[t];
    const double c = std::cos(p.heading), sn = std::sin(p.heading);
    auto q = e2l.apply(p.x + c * m[0] - sn * m[1], p.y + sn * m[0] + c * m[1], m[2]);
    out.push_back({q[0], q[1]});
  }
  return out;
}

NuscCase nusc_case_from_scene(const scene::Scene& s, const std::vector<geom::Vec2>& pred) {
  need_lidar(s);
  if (pred.size() != 6) throw Error("scene " + s.token + ": the prediction must hold 6 points");
  NuscCase c;
  c.name = s.token;
  c.description = s.scenario;
  c.pred = pred;
  c.gt = s.lidar_future;
  c.gt_mask.assign(6, 1);
  for (int t = 0; t < 6 && t < (int)s.future_mask.size(); ++t) c.gt_mask[t] = s.future_mask[t];
  c.history_frames = std::min(2, s.current_index);
  const scene::Rigid3 g2l = s.lidar_to_global.inverse();
  const double* R = g2l.rotation;
  std::map<std::string, size_t> index;
  for (auto& f : s.agent_frames) {
    const int t = (int)std::lround(f.t_s / s.frame_interval_s);
    if (t < -2 || t > 6) continue;
    for (auto& a : f.agents) {
      auto it = index.find(a.token);
      if (it == index.end()) {
        it = index.emplace(a.token, c.agents.size()).first;
        NuscAgent ag;
        ag.id = a.token;
        ag.category = a.category;
        ag.length = a.box.length, ag.width = a.box.width;
        c.agents.push_back(std::move(ag));
      }
      NuscBox b;
      b.t = t;
      auto p = g2l.apply(a.box.center.x, a.box.center.y, a.z);
      b.x = p[0], b.y = p[1];
      // yaw of R_g2l * Rz(h): atan2 of its (1,0) and (0,0) entries.
      const double ch = std::cos(a.box.center.heading), sh = std::sin(a.box.center.heading);
      b.yaw = std::atan2(R[3] * ch + R[4] * sh, R[0] * ch + R[1] * sh);
      b.length = a.box.length, b.width = a.box.width;
      b.num_lidar_pts = a.num_lidar_pts, b.num_radar_pts = a.num_radar_pts;
      b.visibility = a.visibility;
      c.agents[it->second].boxes.push_back(b);
    }
  }
  return c;
}

}  // namespace prix::eval
