#include "prix/scene/scene.h"

#include <cmath>

#include "prix/core/error.h"

namespace prix::scene {

namespace {
constexpr std::pair<AgentType, const char*> kTypeNames[] = {
    {AgentType::Vehicle, "vehicle"},         {AgentType::Pedestrian, "pedestrian"},
    {AgentType::Bicycle, "bicycle"},         {AgentType::TrafficCone, "traffic_cone"},
    {AgentType::Barrier, "barrier"},         {AgentType::CzoneSign, "czone_sign"},
    {AgentType::GenericObject, "generic_object"},
};
template <class T>
const T* find_by_id(const std::vector<T>& v, const std::string& id) {
  for (auto& x : v)
    if (x.id == id) return &x;
  return nullptr;
}
}  // namespace

const char* agent_type_name(AgentType t) {
  for (auto& [k, n] : kTypeNames)
    if (k == t) return n;
  return "?";
}
AgentType agent_type_from_name(const std::string& s) {
  for (auto& [k, n] : kTypeNames)
    if (s == n) return k;
  throw Error("unknown agent type '" + s + "'");
}

const Lane* Map::find_lane(const std::string& id) const { return find_by_id(lanes, id); }
const LaneConnector* Map::find_connector(const std::string& id) const { return find_by_id(lane_connectors, id); }
const Roadblock* Map::find_roadblock(const std::string& id) const { return find_by_id(roadblocks, id); }
const RoadblockConnector* Map::find_roadblock_connector(const std::string& id) const {
  return find_by_id(roadblock_connectors, id);
}

std::array<double, 3> Rigid3::apply(double x, double y, double z) const {
  const double* R = rotation;
  return {R[0] * x + R[1] * y + R[2] * z + translation[0], R[3] * x + R[4] * y + R[5] * z + translation[1],
          R[6] * x + R[7] * y + R[8] * z + translation[2]};
}
Rigid3 Rigid3::inverse() const {
  Rigid3 o;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o.rotation[i * 3 + j] = rotation[j * 3 + i];
  for (int i = 0; i < 3; ++i)
    o.translation[i] = -(o.rotation[i * 3] * translation[0] + o.rotation[i * 3 + 1] * translation[1] +
                         o.rotation[i * 3 + 2] * translation[2]);
  return o;
}
Rigid3 Rigid3::then(const Rigid3& outer) const {
  Rigid3 o;
  const double *A = outer.rotation, *B = rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o.rotation[i * 3 + j] = A[i * 3] * B[j] + A[i * 3 + 1] * B[3 + j] + A[i * 3 + 2] * B[6 + j];
  auto t = outer.apply(translation[0], translation[1], translation[2]);
  for (int i = 0; i < 3; ++i) o.translation[i] = t[i];
  return o;
}

std::vector<geom::Pose2> Scene::future_trajectory(int num_poses) const {
  std::vector<geom::Pose2> out;
  const auto& o = current().rear_axle;
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  for (int i = 1; i <= num_poses; ++i) {
    const size_t k = (size_t)current_index + i;
    if (k >= ego.size()) throw Error("scene " + token + ": needs " + std::to_string(num_poses) + " future frames");
    const auto& p = ego[k].rear_axle;
    const double dx = p.x - o.x, dy = p.y - o.y;
    out.push_back({c * dx + s * dy, -s * dx + c * dy, geom::wrap_angle(p.heading - o.heading)});
  }
  return out;
}

const AgentFrame* Scene::agents_at(double t_s) const {
  const AgentFrame* best = nullptr;
  double bd = 1e18;
  for (auto& f : agent_frames) {
    double d = std::abs(f.t_s - t_s);
    if (d < bd) bd = d, best = &f;
  }
  return (best && bd < 1e-6 + 0.5 / agent_rate_hz) ? best : nullptr;
}

}  // namespace prix::scene
