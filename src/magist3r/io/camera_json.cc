#include "magist3r/io/camera_json.h"

#include <cmath>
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
  MAGIST3R_REQUIRE(v == std::floor(v) && v > 0 && v < 1e6, path, ": field \"", key,
                   "\" must be a positive integer, got ", j[key].dump());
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
