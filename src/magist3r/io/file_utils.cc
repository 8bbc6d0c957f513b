#include "magist3r/io/file_utils.h"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <system_error>

#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {

std::filesystem::path ExecutableDirectory() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return exe.parent_path();
}

std::vector<std::uint8_t> ReadFileBytes(const std::string& path) {
  RequireFile(path, "file");
  std::ifstream in(path, std::ios::binary);
  MAGIST3R_REQUIRE(in.good(), "cannot open file ", path);
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(std::max<std::streamoff>(size, 0)));
  if (!bytes.empty()) in.read(reinterpret_cast<char*>(bytes.data()), size);
  MAGIST3R_REQUIRE(in.good() || in.eof(), "cannot read file ", path);
  return bytes;
}

void WriteFileBytes(const std::string& path, const void* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  MAGIST3R_REQUIRE(out.good(), "cannot open ", path, " for writing");
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  MAGIST3R_REQUIRE(!out.fail(), "failed writing ", path);
}

void RequireFile(const fs::path& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  MAGIST3R_REQUIRE(fs::exists(st), what, " not found: ", path.string());
  MAGIST3R_REQUIRE(!fs::is_directory(st), what, " is a folder, expected a file: ", path.string());
  // A FIFO, socket or device (/dev/zero) would block or never end: only
  // regular files are read.
  MAGIST3R_REQUIRE(fs::is_regular_file(st), what, " is not a regular file (",
                   fs::is_fifo(st) ? "a FIFO" : fs::is_character_file(st) ? "a character device"
                   : fs::is_block_file(st) ? "a block device" : fs::is_socket(st) ? "a socket"
                                                                           : "a special file",
                   "), expected a file: ", path.string());
}

void RequireDirectory(const fs::path& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  MAGIST3R_REQUIRE(fs::exists(st), what, " not found: ", path.string());
  MAGIST3R_REQUIRE(fs::is_directory(st), what, " is not a folder: ", path.string());
}

namespace {
std::vector<fs::path> ListEntries(const fs::path& dir, bool want_dirs) {
  RequireDirectory(dir, "folder");
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code ec2;
    const bool is_dir = it->is_directory(ec2);
    if (is_dir == want_dirs && (want_dirs || it->is_regular_file(ec2))) out.push_back(it->path());
  }
  MAGIST3R_REQUIRE(!ec, "cannot list folder ", dir.string(), ": ", ec.message());
  std::sort(out.begin(), out.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });
  return out;
}
}  // namespace

std::vector<fs::path> ListFiles(const fs::path& dir) { return ListEntries(dir, false); }
std::vector<fs::path> ListSubdirectories(const fs::path& dir) { return ListEntries(dir, true); }

std::string LowerExtension(const fs::path& path) { return ToLower(path.extension().string()); }

std::vector<TextLine> ReadDataLines(const std::string& path) {
  RequireFile(path, "file");
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "cannot open file ", path);
  std::vector<TextLine> lines;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::string trimmed = Trim(line);
    if (!trimmed.empty()) lines.push_back({number, std::move(trimmed)});
  }
  MAGIST3R_REQUIRE(in.eof(), "cannot read file ", path);
  return lines;
}

std::string FormatDouble(double value) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value);
  MAGIST3R_CHECK(ec == std::errc());
  return std::string(buf, ptr);
}

std::string FormatFloat(float value) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value);
  MAGIST3R_CHECK(ec == std::errc());
  return std::string(buf, ptr);
}

}  // namespace magist3r
