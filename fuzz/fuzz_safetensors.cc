#include "fuzz_util.h"
#include "magist3r/io/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return magist3r::fuzz::Run(".safetensors", data, size, [](const std::string& p) {
    auto file = magist3r::SafetensorsFile::Open(p);
    // Read every tensor the header admits: the size checks must hold.
    for (const auto& [name, view] : file->tensors()) {
      if (view.numel() <= (1 << 20)) (void)view.ToFloat();
    }
  });
}
