// Safetensors files (https://github.com/huggingface/safetensors), without torch:
// 8-byte little-endian header length N, N bytes of JSON header
//   {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ...,
//    "__metadata__": {"key": "value"}}
// then the raw little-endian tensor bytes (offsets relative to the data start).
//
// SafetensorsFile memory-maps a file and gives typed views of its tensors;
// SafetensorsWriter writes float32 (and int64/int32) tensors. Every error
// throws magist3r::Error naming the file (and the tensor).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace magist3r {

enum class SafetensorsDtype { kF32, kF16, kBF16, kF64, kI64, kI32, kU8 };

// "F32", "F16", ...
const char* SafetensorsDtypeName(SafetensorsDtype dtype);
std::size_t SafetensorsDtypeSize(SafetensorsDtype dtype);

// "[2, 3, 4]"
std::string ShapeToString(const std::vector<std::int64_t>& shape);

// A tensor inside a mapped file. `data` stays valid while the file is open.
struct TensorView {
  std::string name;
  SafetensorsDtype dtype = SafetensorsDtype::kF32;
  std::vector<std::int64_t> shape;
  const std::uint8_t* data = nullptr;  // not necessarily aligned
  std::size_t num_bytes = 0;

  std::int64_t numel() const;
  // Converts any floating-point (or integer) dtype to float32 into `out`
  // (numel() values).
  void CopyToFloat(float* out) const;
  std::vector<float> ToFloat() const;
  // Integer dtypes (I64, I32, U8) to int64.
  std::vector<std::int64_t> ToInt64() const;
};

class SafetensorsFile {
 public:
  // Maps `path` and parses its header; throws on a missing file, bad length,
  // bad JSON, unknown dtype, or offsets past the end of the file.
  static std::unique_ptr<SafetensorsFile> Open(const std::string& path);
  ~SafetensorsFile();
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;

  const std::string& path() const { return path_; }
  // Tensor names in sorted order.
  std::vector<std::string> Names() const;
  std::size_t size() const { return tensors_.size(); }
  bool Contains(const std::string& name) const { return tensors_.count(name) != 0; }
  // Throws "<path>: no tensor '<name>'" when absent.
  const TensorView& Get(const std::string& name) const;
  // Get() plus a check of the shape; throws naming both shapes.
  const TensorView& Get(const std::string& name, const std::vector<std::int64_t>& shape) const;
  const std::map<std::string, TensorView>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

 private:
  SafetensorsFile() = default;
  std::string path_;
  void* map_ = nullptr;
  std::size_t map_size_ = 0;
  std::map<std::string, TensorView> tensors_;
  std::map<std::string, std::string> metadata_;
};

// Collects tensors (copied) and writes them in one go, sorted by name, with the
// header padded to a multiple of 8 bytes as the reference writer does.
class SafetensorsWriter {
 public:
  void AddF32(const std::string& name, const std::vector<std::int64_t>& shape, const float* data);
  void AddF32(const std::string& name, const std::vector<std::int64_t>& shape,
              const std::vector<float>& data);
  void AddI64(const std::string& name, const std::vector<std::int64_t>& shape,
              const std::vector<std::int64_t>& data);
  void AddI32(const std::string& name, const std::vector<std::int64_t>& shape,
              const std::vector<std::int32_t>& data);
  void SetMetadata(const std::string& key, const std::string& value) { metadata_[key] = value; }
  bool Contains(const std::string& name) const { return tensors_.count(name) != 0; }
  // Throws naming the path if it cannot be written.
  void Write(const std::string& path) const;

 private:
  struct Entry {
    SafetensorsDtype dtype;
    std::vector<std::int64_t> shape;
    std::vector<std::uint8_t> bytes;
  };
  void Add(const std::string& name, SafetensorsDtype dtype, const std::vector<std::int64_t>& shape,
           const void* data, std::size_t num_bytes);
  std::map<std::string, Entry> tensors_;
  std::map<std::string, std::string> metadata_;
};

// IEEE half / bfloat16 bit patterns to float.
float HalfToFloat(std::uint16_t h);
float BFloat16ToFloat(std::uint16_t b);

}  // namespace magist3r
