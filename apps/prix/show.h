// The one scene picture (`prix show`, and `prix world show` kept as its alias): stitched cameras
// above a BEV picture, for a scene of any source.
#pragma once
#include <string>

namespace prix::app {

// `scene` is a token or, when the source has no such token, an index into the sorted tokens of
// all its splits. The picture (.png / .jpg / .jpeg) is written atomically. Throws prix::Error.
void show_scene(const std::string& data_spec, const std::string& scene, const std::string& picture, const std::string& verb);

}  // namespace prix::app
