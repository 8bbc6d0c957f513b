#include "magist3r/testing/scene_fixture.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <map>

#include "magist3r/util/check.h"

namespace magist3r::e2e {
namespace fs = std::filesystem;
namespace {

struct TempRoot {
  fs::path path;
  TempRoot() {
    path = fs::temp_directory_path() / ("magist3r_e2e_" + std::to_string(getpid()));
    fs::create_directories(path);
  }
  ~TempRoot() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

TempRoot& Root() {
  static TempRoot root;
  return root;
}

}  // namespace

std::string TempFolder(const std::string& name) {
  const fs::path p = Root().path / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

std::string GeneratedScene(const std::string& name, int rooms, int agents, int frames,
                           double overlap, std::uint64_t seed, int width, int height,
                           bool look_alike) {
  synthetic::SimulateOptions o;
  o.scene.type = "apartment";
  o.scene.num_rooms = rooms;
  o.scene.seed = seed;
  o.trajectory.num_agents = agents;
  o.trajectory.num_frames = frames;
  o.trajectory.overlap = overlap;
  o.trajectory.seed = seed;
  o.scene.look_alike = look_alike;
  o.width = width;
  o.height = height;
  o.hfov_deg = 90;
  o.progress = false;
  // Keyed on every parameter of the scene, not on its name: two tests that
  // ask for the same name with other parameters get an error, not the other
  // test's scene.
  static std::map<std::string, std::string> cache;  // name -> parameters
  const std::string parameters = synthetic::ParametersToJson(o).dump();
  const std::string dir = (Root().path / name).string();
  if (auto it = cache.find(name); it != cache.end()) {
    MAGIST3R_CHECK(it->second == parameters, "e2e scene '", name,
                   "' was generated before with other parameters: ", it->second, " vs ", parameters);
    return dir;
  }
  synthetic::SimulateDataset(o, dir);
  cache[name] = parameters;
  return dir;
}

}  // namespace magist3r::e2e
