// A fuzz input as a file (the readers read files, so the real open/size
// checks are exercised) and the rule of every target: a reader may only fail
// with magist3r::Error. Any other exception, a crash, a sanitizer report or a
// MAGIST3R_CHECK abort is a bug that libFuzzer reports.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "magist3r/util/check.h"

namespace magist3r::fuzz {

inline const std::string& InputPath(const char* ext) {
  static const std::string path = [ext] {
    const char* dir = std::getenv("TMPDIR");
    return std::string(dir && *dir ? dir : "/tmp") + "/magist3r_fuzz_" + std::to_string(::getpid()) + ext;
  }();
  return path;
}

inline void WriteInput(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

template <typename Read>
int Run(const char* ext, const std::uint8_t* data, std::size_t size, Read read) {
  const std::string& path = InputPath(ext);
  WriteInput(path, data, size);
  try {
    read(path);
  } catch (const magist3r::Error&) {
    // A clear error is the expected outcome for malformed input.
  }
  return 0;
}

}  // namespace magist3r::fuzz
