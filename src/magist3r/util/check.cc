#include "magist3r/util/check.h"

#include <cstdio>
#include <cstdlib>

namespace magist3r::internal {

void CheckFailed(const char* file, int line, const char* condition, const std::string& message) {
  std::fprintf(stderr, "magist3r: internal check failed at %s:%d: %s %s\n", file, line, condition,
               message.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace magist3r::internal
