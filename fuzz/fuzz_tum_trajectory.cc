#include "fuzz_util.h"
#include "magist3r/io/trajectory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return magist3r::fuzz::Run(".tum", data, size, [](const std::string& p) { magist3r::ReadTumTrajectory(p); });
}
