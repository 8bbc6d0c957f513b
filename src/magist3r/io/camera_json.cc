#include "magist3r/io/camera_json.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <fstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

double Number(const nlohmann::json& j, const char* key, const std::string& path) {
  MAGIST3R_REQUIRE(j.contains(key), path, ": missing field \"", key, "\"");
  MAGIST3R_REQUIRE(j[key].is_number(), path, ": field \"", key, "\" must be a number, got ",
                   j[key].dump());
  return j[key].get<double>();
}

int Integer(const nlohmann::json& j, const char* key, const std::string& path) {
  const double v = Number(j, key, path);
  MAGIST3R_REQUIRE(v == std::floor(v) && v > 0 && v <= 65536, path, ": field \"", key,
                   "\" must be an integer in [1, 65536], got ", j[key].dump());
  return static_cast<int>(v);
}

}  // namespace

CameraFile ReadCameraJson(const std::string& path) {
  RequireFile(path, "camera file");
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "cannot open camera file ", path);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    ThrowError(path, ": invalid JSON: ", e.what());
  }
  MAGIST3R_REQUIRE(j.is_object(), path, ": expected a JSON object");
  CameraFile out;
  out.camera = PinholeCamera(Number(j, "fx", path), Number(j, "fy", path), Number(j, "cx", path),
                             Number(j, "cy", path), Integer(j, "width", path),
                             Integer(j, "height", path));
  out.camera.Check(path);
  // Absurd intrinsics would only show up much later as an empty map: bound
  // them here (a horizontal field of view between about 0.06 and 179.9
  // degrees, the principal point within a frame of the image).
  const PinholeCamera& c = out.camera;
  const double size = std::max(c.width, c.height);
  for (const auto& [key, f] : {std::pair<const char*, double>{"fx", c.fx}, {"fy", c.fy}})
    MAGIST3R_REQUIRE(f >= 1e-3 * size && f <= 1e3 * size, path, ": field \"", key, "\" must be in [",
                     1e-3 * size, ", ", 1e3 * size, "] pixels for a ", c.width, "x", c.height,
                     " image, got ", f);
  MAGIST3R_REQUIRE(c.cx >= -c.width && c.cx <= 2.0 * c.width, path, ": field \"cx\" must be in [",
                   -c.width, ", ", 2 * c.width, "] for a ", c.width, "-pixel-wide image, got ", c.cx);
  MAGIST3R_REQUIRE(c.cy >= -c.height && c.cy <= 2.0 * c.height, path, ": field \"cy\" must be in [",
                   -c.height, ", ", 2 * c.height, "] for a ", c.height, "-pixel-high image, got ", c.cy);
  if (j.contains("depth_scale")) {
    const double s = Number(j, "depth_scale", path);
    MAGIST3R_REQUIRE(std::isfinite(s) && s > 0, path,
                     ": field \"depth_scale\" must be positive, got ", s);
    out.depth_scale = s;
  }
  return out;
}

void WriteCameraJson(const std::string& path, const PinholeCamera& camera,
                     std::optional<double> depth_scale) {
  nlohmann::json j;
  j["width"] = camera.width;
  j["height"] = camera.height;
  j["fx"] = camera.fx;
  j["fy"] = camera.fy;
  j["cx"] = camera.cx;
  j["cy"] = camera.cy;
  if (depth_scale) j["depth_scale"] = *depth_scale;
  const std::string text = j.dump(2) + "\n";
  WriteFileBytes(path, text.data(), text.size());
}

}  // namespace magist3r
