// Test helpers for io: a temporary folder and synthetic images.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "magist3r/io/image.h"
#include "magist3r/util/check.h"

namespace magist3r::testing {

// A fresh folder under the system temp dir, removed with its contents.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// A smooth colour pattern that depends on `seed` (JPEG-friendly).
RgbImage PatternImage(int width, int height, int seed);
// Truncates a file to `keep` bytes.
void TruncateFile(const std::string& path, std::size_t keep);
// Writes `text` to a file (creating parent folders).
void WriteText(const std::string& path, const std::string& text);

}  // namespace magist3r::testing

// Expects `statement` to throw magist3r::Error whose message contains every
// one of the given substrings.
#define EXPECT_ERROR_CONTAINS(statement, ...)                                    \
  do {                                                                           \
    try {                                                                        \
      statement;                                                                 \
      ADD_FAILURE() << "expected magist3r::Error from " #statement;              \
    } catch (const ::magist3r::Error& e) {                                       \
      for (const std::string& s : std::initializer_list<std::string>{__VA_ARGS__}) \
        EXPECT_NE(std::string(e.what()).find(s), std::string::npos)              \
            << "message '" << e.what() << "' does not contain '" << s << "'";    \
    }                                                                            \
  } while (false)
