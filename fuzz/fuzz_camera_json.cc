#include "fuzz_util.h"
#include "magist3r/io/camera_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return magist3r::fuzz::Run(".json", data, size, [](const std::string& p) { magist3r::ReadCameraJson(p); });
}
