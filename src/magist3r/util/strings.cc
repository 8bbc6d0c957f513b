#include "magist3r/util/strings.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>

#include "magist3r/util/check.h"

namespace magist3r {

std::string Trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

std::vector<std::string> SplitWhitespace(std::string_view s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    std::size_t j = i;
    while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
    if (j > i) out.emplace_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

std::vector<std::string> Split(std::string_view s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= s.size(); ++i) {
    if (i == s.size() || s[i] == sep) {
      out.emplace_back(s.substr(start, i - start));
      start = i + 1;
    }
  }
  return out;
}

bool StartsWith(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }
bool EndsWith(std::string_view s, std::string_view x) {
  return s.size() >= x.size() && s.substr(s.size() - x.size()) == x;
}

std::string ToLower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

double ParseDouble(std::string_view s, std::string_view where) {
  const std::string str = Trim(s);
  char* end = nullptr;
  const double v = std::strtod(str.c_str(), &end);
  MAGIST3R_REQUIRE(!str.empty() && end == str.c_str() + str.size(), where,
                   ": expected a number, got '", str, "'");
  MAGIST3R_REQUIRE(std::isfinite(v), where, ": number '", str, "' is not finite");
  return v;
}

long long ParseInt(std::string_view s, std::string_view where) {
  const std::string str = Trim(s);
  long long v = 0;
  const auto [ptr, ec] = std::from_chars(str.data(), str.data() + str.size(), v);
  MAGIST3R_REQUIRE(!str.empty() && ec == std::errc() && ptr == str.data() + str.size(), where,
                   ": expected an integer, got '", str, "'");
  return v;
}

std::string Join(const std::vector<std::string>& parts, std::string_view sep) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i > 0) out += sep;
    out += parts[i];
  }
  return out;
}

HostPort SplitHostPort(const std::string& address, const std::string& option, int min_port) {
  const std::size_t colon = address.rfind(':');
  MAGIST3R_REQUIRE(colon != std::string::npos && colon > 0, option, ": expected HOST:PORT, got '", address, "'");
  const std::string port = address.substr(colon + 1);
  MAGIST3R_REQUIRE(!port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos &&
                       std::stoi(port) >= min_port && std::stoi(port) <= 65535,
                   option, ": the port of '", address, "' must be a number in [", min_port, ", 65535]");
  return {address.substr(0, colon), std::stoi(port)};
}

}  // namespace magist3r
