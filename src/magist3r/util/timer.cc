#include "magist3r/util/timer.h"

#include <fstream>
#include <sstream>
#include <string>

namespace magist3r {
namespace {
std::int64_t ReadStatusKb(const std::string& key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) == 0) {
      std::istringstream ss(line.substr(key.size()));
      std::int64_t kb = 0;
      ss >> kb;
      return kb * 1024;
    }
  }
  return 0;
}
}  // namespace

std::int64_t PeakRssBytes() { return ReadStatusKb("VmHWM:"); }
std::int64_t CurrentRssBytes() { return ReadStatusKb("VmRSS:"); }

}  // namespace magist3r
