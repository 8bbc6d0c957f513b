// Small file helpers shared by the io readers and writers. Every function
// throws magist3r::Error naming the path on failure.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace magist3r {

// Whole file as bytes; throws if it is missing, a folder, or unreadable.
std::vector<std::uint8_t> ReadFileBytes(const std::string& path);
void WriteFileBytes(const std::string& path, const void* data, std::size_t size);

// Throw "<what> not found: <path>" (or "... is not a file/folder").
void RequireFile(const std::filesystem::path& path, const std::string& what);
void RequireDirectory(const std::filesystem::path& path, const std::string& what);

// Sorted (by file name, byte order) regular files / subfolders of `dir`.
std::vector<std::filesystem::path> ListFiles(const std::filesystem::path& dir);
std::vector<std::filesystem::path> ListSubdirectories(const std::filesystem::path& dir);

// The folder of the running executable (/proc/self/exe), or "" where that
// cannot be read. Installed data is found relative to it.
std::filesystem::path ExecutableDirectory();

// Lowercase extension with the dot (".jpg"), or "".
std::string LowerExtension(const std::filesystem::path& path);

// The lines of a text file that hold data: '#' starts a comment, blank lines
// are skipped. `number` is the 1-based line number in the file.
struct TextLine {
  int number = 0;
  std::string text;
};
std::vector<TextLine> ReadDataLines(const std::string& path);

// Shortest decimal text that reads back to exactly the same double.
std::string FormatDouble(double value);
// The same for a float (shortest text that reads back to the same float).
std::string FormatFloat(float value);

}  // namespace magist3r
