// Small string helpers used by file readers: splitting, trimming and number
// parsing that reports the file and line of a bad value.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace magist3r {

std::string Trim(std::string_view s);
// Splits on any run of whitespace; no empty fields.
std::vector<std::string> SplitWhitespace(std::string_view s);
// Splits on `sep`, keeping empty fields.
std::vector<std::string> Split(std::string_view s, char sep);
bool StartsWith(std::string_view s, std::string_view prefix);
bool EndsWith(std::string_view s, std::string_view suffix);
std::string ToLower(std::string_view s);
// The parts with `sep` between them.
std::string Join(const std::vector<std::string>& parts, std::string_view sep);

// Parses the whole of `s` as a number; on failure throws magist3r::Error
// "<where>: expected a number, got '<s>'". `where` is e.g. "traj.txt:12".
double ParseDouble(std::string_view s, std::string_view where);
long long ParseInt(std::string_view s, std::string_view where);

// "HOST:PORT" (the last ':' splits, so "[::1]:50051" works) with the port a
// number in [min_port, 65535]; throws magist3r::Error naming `option`.
struct HostPort {
  std::string host;
  int port = 0;
};
HostPort SplitHostPort(const std::string& address, const std::string& option, int min_port);

}  // namespace magist3r
