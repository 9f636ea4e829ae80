// `prix show --data SPEC --scene TOKEN --out PICTURE`: one scene of any source, drawn.
#include "show.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/log.h"
#include "prix/data/features.h"
#include "prix/data/source_spec.h"
#include "prix/viz/bev.h"
#include "prix/viz/camera_overlay.h"
#include "verb.h"

namespace prix::app {

void show_scene(const std::string& data_spec, const std::string& scene, const std::string& picture, const std::string& verb) {
  std::string ext = std::filesystem::path(picture).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg") throw FileError(picture, "picture must end in .png, .jpg or .jpeg");
  const auto source = data::open_scene_source(data_spec);
  std::string token = scene;
  if (!source->has(token) && !token.empty() && token.size() < 16 && token.find_first_not_of("0123456789") == std::string::npos) {
    std::vector<std::string> all;
    for (auto& sp : source->splits())
      for (auto& t : source->tokens(sp)) all.push_back(t);
    std::sort(all.begin(), all.end());
    all.erase(std::unique(all.begin(), all.end()), all.end());  // a token may be in several splits
    const size_t i = std::stoul(token);
    if (i >= all.size())
      throw Error(verb + ": scene index " + token + " out of range (" + source->name() + " has " + std::to_string(all.size()) + " scenes)");
    token = all[i];
  }
  if (!source->has(token)) throw Error(verb + ": " + source->name() + " has no scene '" + token + "'");
  const scene::Scene s = source->load(token, true);
  viz::BevStyle st;
  st.width = 1024, st.height = 576;
  cv::Mat out = viz::draw_bev(s, st);
  if (!s.cameras.empty()) {  // golden-case-like sources may carry no cameras: the BEV alone then
    // Three front views (cam_l0 | cam_f0 | cam_r0) as the model sees them; nuScenes' six-view
    // panorama needs a width that splits in six, and 1536 x 144 keeps each 16:9 view whole.
    const bool six = std::none_of(s.cameras.begin(), s.cameras.end(), [](const scene::Camera& c) { return c.name == "cam_f0"; });
    const int w = six ? 1536 : 1024, h = six ? 144 : 256;
    out = viz::stack_above(viz::stitched_bgr(s, w, h), out);
  }
  write_file_atomic(picture, ext == ".png" ? encode_png(out.data, out.cols, out.rows, out.channels(), out.step[0], picture)
                                           : encode_jpeg(out.data, out.cols, out.rows, out.channels(), out.step[0], 95, picture));  // imencode's default
  log_info(verb + ": " + token + " of " + source->name() + " -> " + picture);
}

}  // namespace prix::app

namespace {
struct ShowOpts {
  std::string data, scene, picture;
};

prix::app::Verb show_verb("show", "draw one scene of any source: stitched cameras above a BEV picture", [](CLI::App& sub) {
  auto o = std::make_shared<ShowOpts>();
  sub.add_option("--data", o->data, "scene source: world:DIR, a dataset folder, navsim:... or nuscenes:ROOT[,version=...]")->required();
  sub.add_option("--scene", o->scene, "scene token (or index into the sorted tokens of all splits)")->required();
  sub.add_option("--out", o->picture, "output picture (.png / .jpg)")->required();
  return std::function<int()>([o] {
    prix::app::show_scene(o->data, o->scene, o->picture, "show");
    return 0;
  });
});
}  // namespace
