#include "prix/model/feature_spec.h"

namespace prix::model {

data::FeatureSpec feature_spec_for(const ModelConfig& c) {
  data::FeatureSpec s;
  s.image_width = c.image_w, s.image_height = c.image_h;
  s.bev_rows = c.bev_h, s.bev_cols = c.bev_w;
  // The BEV target always covers 32 m ahead x 64 m wide; smaller maps use coarser pixels.
  s.bev_pixel_m = 32.0 / c.bev_h;
  s.num_agents = c.num_agents;
  s.num_poses = c.num_poses;
  s.three_camera_stitch_only = c.planner == "diffusion" && c.planner_grid_sampling == "camera";
  return s;
}

}  // namespace prix::model
