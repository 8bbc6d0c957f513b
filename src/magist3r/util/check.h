// Errors and checks.
//
// Two kinds of failure, kept apart on purpose (see docs/design.md):
//  - user errors (a bad path, a corrupt file, a bad option): throw magist3r::Error
//    with a message that names the file or option and what is wrong. The CLI
//    prints it and exits non-zero. Use MAGIST3R_REQUIRE / ThrowError.
//  - programming errors (a broken invariant): MAGIST3R_CHECK aborts loudly with
//    the location. They are never caught.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace magist3r {

// A user-facing error. what() is the complete message for the user.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

namespace internal {
inline void AppendAll(std::ostringstream&) {}
template <typename T, typename... Rest>
void AppendAll(std::ostringstream& os, const T& first, const Rest&... rest) {
  os << first;
  AppendAll(os, rest...);
}
[[noreturn]] void CheckFailed(const char* file, int line, const char* condition,
                              const std::string& message);
}  // namespace internal

// Concatenates the arguments with operator<<.
template <typename... Args>
std::string StrCat(const Args&... args) {
  std::ostringstream os;
  internal::AppendAll(os, args...);
  return os.str();
}

// Throws magist3r::Error with the concatenated message.
template <typename... Args>
[[noreturn]] void ThrowError(const Args&... args) {
  throw Error(StrCat(args...));
}

}  // namespace magist3r

// User error: throws magist3r::Error(message) when `cond` is false.
#define MAGIST3R_REQUIRE(cond, ...)                    \
  do {                                                 \
    if (!(cond)) ::magist3r::ThrowError(__VA_ARGS__);  \
  } while (false)

// Programming error: prints file, line, condition and message, then aborts.
#define MAGIST3R_CHECK(cond, ...)                                                  \
  do {                                                                             \
    if (!(cond))                                                                   \
      ::magist3r::internal::CheckFailed(__FILE__, __LINE__, #cond,                 \
                                        ::magist3r::StrCat("" __VA_OPT__(, ) __VA_ARGS__)); \
  } while (false)
