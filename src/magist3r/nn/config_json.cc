#include "magist3r/nn/config_json.h"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <sstream>

#include "magist3r/util/check.h"

namespace magist3r::nn {

nlohmann::json ParseConfigObject(const std::string& text, const std::string& source, const std::string& what) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    ThrowError(source, ": not valid JSON (", e.what(), ")");
  }
  MAGIST3R_REQUIRE(doc.is_object(), source, ": the ", what, " config must be a JSON object");
  if (!doc.contains("config")) return doc;
  MAGIST3R_REQUIRE(doc.at("config").is_object(), source, ": 'config' must be a JSON object");
  return doc.at("config");
}

std::string ReadConfigFile(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "cannot read ", what, " config ", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int ConfigInt(const nlohmann::json& v, const std::string& key, const std::string& source) {
  constexpr long long kMax = 1 << 20;
  MAGIST3R_REQUIRE(v.is_number_integer(), source, ": config field '", key,
                   "' has the wrong type: must be an integer, got ", v.dump());
  const long long x = v.is_number_unsigned()
                          ? static_cast<long long>(std::min<std::uint64_t>(v.get<std::uint64_t>(), kMax + 1))
                          : v.get<long long>();
  MAGIST3R_REQUIRE(x >= -kMax && x <= kMax, source, ": config field '", key, "' is out of range, got ", v.dump());
  return static_cast<int>(x);
}

}  // namespace magist3r::nn
