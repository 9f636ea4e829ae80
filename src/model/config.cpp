#include "prix/model/config.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/config.h"

namespace prix::model {

int ModelConfig::tokens_h() const { return image_h / 32; }
int ModelConfig::tokens_w() const { return image_w / 32; }

std::vector<int> ModelConfig::stage_channels() const {
  const int w = backbone_base_width;
  if (backbone == "resnet50") return {4 * w, 8 * w, 16 * w, 32 * w};
  return {w, 2 * w, 4 * w, 8 * w};
}

void ModelConfig::validate(const std::string& src) const {
  if (image_h % 32 || image_w % 32) throw ConfigError(src, "image_h/image_w", "must be multiples of 32");
  if (cart_mode == "shared" && cart_dim % cart_heads)
    throw ConfigError(src, "cart_dim", "must be divisible by cart_heads");
  if (cart_mode == "separate")
    for (int c : stage_channels())
      if (c % cart_heads) throw ConfigError(src, "cart_heads", "must divide every stage width");
  if (cart_pool_h * cart_pool_w <= 0) throw ConfigError(src, "cart_pool_h", "must be positive");
  if (d_model % tf_heads || d_model % diff_heads) throw ConfigError(src, "d_model", "must be divisible by the head counts");
  if (!status_scale.empty()) {
    if ((int)status_scale.size() != status_dim)
      throw ConfigError(src, "status_scale", "needs status_dim (" + std::to_string(status_dim) + ") values, got " +
                                                 std::to_string(status_scale.size()));
    for (double v : status_scale)
      if (!(std::isfinite(v) && v > 0)) throw ConfigError(src, "status_scale", "values must be finite and > 0");
  }
}

ModelConfig model_config_from_yaml(const std::string& yaml, const std::string& source) {
  ModelConfig c;
  ConfigReader r = ConfigReader::from_string(yaml, source);
  r.get("name", c.name);
  r.get_choice("architecture", c.architecture, {"prix", "ego_status_mlp"});
  r.get("ego_mlp_hidden", c.ego_mlp_hidden, 8, 16384);
  r.get_choice("backbone", c.backbone, {"resnet18", "resnet34", "resnet50"});
  r.get("backbone_base_width", c.backbone_base_width, 4, 256);
  r.get_choice("cart_mode", c.cart_mode, {"shared", "separate", "none"});
  r.get("cart_dim", c.cart_dim, 8, 4096);
  r.get("cart_blocks", c.cart_blocks, 1, 24);
  r.get("cart_heads", c.cart_heads, 1, 64);
  r.get("cart_mlp_ratio", c.cart_mlp_ratio, 1, 16);
  r.get("cart_dropout", c.cart_dropout, 0.0, 0.9);
  r.get("cart_pool_h", c.cart_pool_h, 1, 256);
  r.get("cart_pool_w", c.cart_pool_w, 1, 256);
  r.get("fpn_dim", c.fpn_dim, 8, 1024);
  r.get("grid_h", c.grid_h, 4, 512);
  r.get("grid_w", c.grid_w, 4, 512);
  r.get("image_h", c.image_h, 32, 4096);
  r.get("image_w", c.image_w, 32, 8192);
  r.get("d_model", c.d_model, 8, 4096);
  r.get("tf_heads", c.tf_heads, 1, 64);
  r.get("tf_ffn", c.tf_ffn, 8, 16384);
  r.get("tf_layers", c.tf_layers, 1, 24);
  r.get("num_agents", c.num_agents, 1, 256);
  r.get("status_dim", c.status_dim, 1, 64);
  r.get("status_scale", c.status_scale);
  r.get("bev_classes", c.bev_classes, 2, 64);
  r.get("bev_h", c.bev_h, 4, 1024);
  r.get("bev_w", c.bev_w, 4, 1024);
  r.get_choice("planner", c.planner, {"diffusion", "mlp", "transformer", "lstm"});
  r.get("num_poses", c.num_poses, 1, 64);
  r.get("num_anchors", c.num_anchors, 1, 256);
  r.get("diff_layers", c.diff_layers, 1, 8);
  r.get("diff_heads", c.diff_heads, 1, 64);
  r.get("diff_ffn", c.diff_ffn, 8, 16384);
  r.get("diff_dropout", c.diff_dropout, 0.0, 0.9);
  r.get("planner_grid_range_m", c.planner_grid_range_m, 1.0, 1000.0);
  r.get_choice("planner_grid_sampling", c.planner_grid_sampling, {"metric", "camera"});
  r.get("agent_mlp_hidden", c.agent_mlp_hidden, 8, 16384);
  r.finish();
  c.validate(source);
  return c;
}

ModelConfig load_model_config(const std::string& path) {
  return model_config_from_yaml(read_file(path), path);
}

namespace {
// The name as one YAML scalar: plain where that reads back as the same string (every preset's
// name), quoted and escaped otherwise ("a: b", "#x", "", a line break), so the written config
// (checkpoint metadata, a run's model_config.yaml) loads again as the same config.
std::string yaml_scalar(const std::string& s) {
  YAML::Emitter e;
  e << s;
  return e.c_str();
}
// The shortest %g form (at least 6 significant digits, the stream default used before) that
// reads back as the same double: 0.1 stays "0.1", 0.1234567 is no longer cut to 0.123457.
std::string exact_double(double v) {
  char buf[32];
  for (int p = 6; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}
}  // namespace

std::string ModelConfig::to_yaml() const {
  std::ostringstream o;
  o << "name: " << yaml_scalar(name) << "\narchitecture: " << architecture << "\nego_mlp_hidden: " << ego_mlp_hidden << "\nbackbone: " << backbone << "\nbackbone_base_width: " << backbone_base_width
    << "\ncart_mode: " << cart_mode << "\ncart_dim: " << cart_dim << "\ncart_blocks: " << cart_blocks
    << "\ncart_heads: " << cart_heads << "\ncart_mlp_ratio: " << cart_mlp_ratio << "\ncart_dropout: " << exact_double(cart_dropout)
    << "\ncart_pool_h: " << cart_pool_h << "\ncart_pool_w: " << cart_pool_w << "\nfpn_dim: " << fpn_dim
    << "\ngrid_h: " << grid_h << "\ngrid_w: " << grid_w << "\nimage_h: " << image_h << "\nimage_w: " << image_w
    << "\nd_model: " << d_model << "\ntf_heads: " << tf_heads << "\ntf_ffn: " << tf_ffn << "\ntf_layers: " << tf_layers
    << "\nnum_agents: " << num_agents << "\nstatus_dim: " << status_dim << "\nbev_classes: " << bev_classes
    << "\nbev_h: " << bev_h << "\nbev_w: " << bev_w << "\nplanner: " << planner << "\nnum_poses: " << num_poses
    << "\nnum_anchors: " << num_anchors << "\ndiff_layers: " << diff_layers << "\ndiff_heads: " << diff_heads
    << "\ndiff_ffn: " << diff_ffn << "\ndiff_dropout: " << exact_double(diff_dropout) << "\nagent_mlp_hidden: " << agent_mlp_hidden
    << "\n";
  if (planner_grid_range_m != 32.0) o << "planner_grid_range_m: " << exact_double(planner_grid_range_m) << "\n";
  if (planner_grid_sampling != "metric") o << "planner_grid_sampling: " << planner_grid_sampling << "\n";
  if (!status_scale.empty()) {
    o << "status_scale: [";
    for (size_t i = 0; i < status_scale.size(); ++i) o << (i ? ", " : "") << exact_double(status_scale[i]);
    o << "]\n";
  }
  return o.str();
}

}  // namespace prix::model
