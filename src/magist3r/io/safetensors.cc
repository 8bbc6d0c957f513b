#include "magist3r/io/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

bool ParseDtype(const std::string& s, SafetensorsDtype* dtype) {
  static const std::map<std::string, SafetensorsDtype> kNames = {
      {"F32", SafetensorsDtype::kF32}, {"F16", SafetensorsDtype::kF16},
      {"BF16", SafetensorsDtype::kBF16}, {"F64", SafetensorsDtype::kF64},
      {"I64", SafetensorsDtype::kI64}, {"I32", SafetensorsDtype::kI32},
      {"U8", SafetensorsDtype::kU8}};
  auto it = kNames.find(s);
  if (it == kNames.end()) return false;
  *dtype = it->second;
  return true;
}

template <typename T>
T LoadUnaligned(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace

const char* SafetensorsDtypeName(SafetensorsDtype dtype) {
  switch (dtype) {
    case SafetensorsDtype::kF32: return "F32";
    case SafetensorsDtype::kF16: return "F16";
    case SafetensorsDtype::kBF16: return "BF16";
    case SafetensorsDtype::kF64: return "F64";
    case SafetensorsDtype::kI64: return "I64";
    case SafetensorsDtype::kI32: return "I32";
    case SafetensorsDtype::kU8: return "U8";
  }
  return "?";
}

std::size_t SafetensorsDtypeSize(SafetensorsDtype dtype) {
  switch (dtype) {
    case SafetensorsDtype::kF32: return 4;
    case SafetensorsDtype::kF16: return 2;
    case SafetensorsDtype::kBF16: return 2;
    case SafetensorsDtype::kF64: return 8;
    case SafetensorsDtype::kI64: return 8;
    case SafetensorsDtype::kI32: return 4;
    case SafetensorsDtype::kU8: return 1;
  }
  return 0;
}

std::string ShapeToString(const std::vector<std::int64_t>& shape) {
  std::ostringstream os;
  os << "[";
  for (std::size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
  os << "]";
  return os.str();
}

float HalfToFloat(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  std::uint32_t exponent = (h >> 10) & 0x1fu;
  std::uint32_t mantissa = h & 0x3ffu;
  std::uint32_t bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      exponent = 127 - 15 + 1;
      while ((mantissa & 0x400u) == 0) {
        mantissa <<= 1;
        --exponent;
      }
      mantissa &= 0x3ffu;
      bits = sign | (exponent << 23) | (mantissa << 13);
    }
  } else if (exponent == 0x1f) {  // inf / nan
    bits = sign | 0x7f800000u | (mantissa << 13);
  } else {
    bits = sign | ((exponent + 127 - 15) << 23) | (mantissa << 13);
  }
  float f;
  std::memcpy(&f, &bits, sizeof(f));
  return f;
}

float BFloat16ToFloat(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, sizeof(f));
  return f;
}

std::int64_t TensorView::numel() const {
  std::int64_t n = 1;
  for (auto d : shape) MAGIST3R_CHECK(!__builtin_mul_overflow(n, d, &n), "tensor '", name, "': numel overflows");
  return n;
}

void TensorView::CopyToFloat(float* out) const {
  const std::int64_t n = numel();
  switch (dtype) {
    case SafetensorsDtype::kF32:
      std::memcpy(out, data, static_cast<std::size_t>(n) * 4);
      break;
    case SafetensorsDtype::kF16:
      for (std::int64_t i = 0; i < n; ++i) out[i] = HalfToFloat(LoadUnaligned<std::uint16_t>(data + 2 * i));
      break;
    case SafetensorsDtype::kBF16:
      for (std::int64_t i = 0; i < n; ++i)
        out[i] = BFloat16ToFloat(LoadUnaligned<std::uint16_t>(data + 2 * i));
      break;
    case SafetensorsDtype::kF64:
      for (std::int64_t i = 0; i < n; ++i) out[i] = static_cast<float>(LoadUnaligned<double>(data + 8 * i));
      break;
    case SafetensorsDtype::kI64:
      for (std::int64_t i = 0; i < n; ++i)
        out[i] = static_cast<float>(LoadUnaligned<std::int64_t>(data + 8 * i));
      break;
    case SafetensorsDtype::kI32:
      for (std::int64_t i = 0; i < n; ++i)
        out[i] = static_cast<float>(LoadUnaligned<std::int32_t>(data + 4 * i));
      break;
    case SafetensorsDtype::kU8:
      for (std::int64_t i = 0; i < n; ++i) out[i] = static_cast<float>(data[i]);
      break;
  }
}

std::vector<float> TensorView::ToFloat() const {
  std::vector<float> out(static_cast<std::size_t>(numel()));
  CopyToFloat(out.data());
  return out;
}

std::vector<std::int64_t> TensorView::ToInt64() const {
  const std::int64_t n = numel();
  std::vector<std::int64_t> out(static_cast<std::size_t>(n));
  switch (dtype) {
    case SafetensorsDtype::kI64:
      for (std::int64_t i = 0; i < n; ++i) out[i] = LoadUnaligned<std::int64_t>(data + 8 * i);
      break;
    case SafetensorsDtype::kI32:
      for (std::int64_t i = 0; i < n; ++i) out[i] = LoadUnaligned<std::int32_t>(data + 4 * i);
      break;
    case SafetensorsDtype::kU8:
      for (std::int64_t i = 0; i < n; ++i) out[i] = data[i];
      break;
    default:
      ThrowError("tensor '", name, "' has dtype ", SafetensorsDtypeName(dtype),
                 ", expected an integer dtype");
  }
  return out;
}

std::unique_ptr<SafetensorsFile> SafetensorsFile::Open(const std::string& path) {
  std::unique_ptr<SafetensorsFile> file(new SafetensorsFile());
  file->path_ = path;
  RequireFile(path, "safetensors file");
  // O_NONBLOCK: a FIFO swapped in after the check must not block the open.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);
  MAGIST3R_REQUIRE(fd >= 0, "cannot open safetensors file ", path, ": ", std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    ThrowError("safetensors file ", path, " is not a regular file");
  }
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  if (size < 8) {
    ::close(fd);
    ThrowError("safetensors file ", path, " is truncated: ", size,
               " bytes, less than the 8-byte header length");
  }
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  MAGIST3R_REQUIRE(map != MAP_FAILED, "cannot memory-map ", path, ": ", std::strerror(errno));
  file->map_ = map;
  file->map_size_ = size;
  const auto* bytes = static_cast<const std::uint8_t*>(map);

  const std::uint64_t header_len = LoadUnaligned<std::uint64_t>(bytes);
  MAGIST3R_REQUIRE(header_len <= size - 8, "safetensors file ", path, " is truncated or corrupt: header length ",
                   header_len, " exceeds the file size ", size);
  MAGIST3R_REQUIRE(header_len >= 2 && bytes[8] == '{', "safetensors file ", path,
                   " has a bad header (not a JSON object; wrong file type?)");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes + 8, bytes + 8 + header_len);
  } catch (const nlohmann::json::exception& e) {
    ThrowError("safetensors file ", path, " has a corrupt JSON header: ", e.what());
  }
  MAGIST3R_REQUIRE(header.is_object(), "safetensors file ", path, ": header is not a JSON object");
  const std::uint8_t* data_start = bytes + 8 + header_len;
  const std::size_t data_size = size - 8 - header_len;

  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& entry = it.value();
    if (name == "__metadata__") {
      MAGIST3R_REQUIRE(entry.is_object(), "safetensors file ", path, ": __metadata__ is not an object");
      for (auto m = entry.begin(); m != entry.end(); ++m) {
        MAGIST3R_REQUIRE(m.value().is_string(), "safetensors file ", path, ": metadata '", m.key(),
                         "' is not a string");
        file->metadata_[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const std::string where = StrCat("safetensors file ", path, ", tensor '", name, "'");
    MAGIST3R_REQUIRE(entry.is_object() && entry.contains("dtype") && entry.contains("shape") &&
                         entry.contains("data_offsets"),
                     where, ": entry needs dtype, shape and data_offsets");
    TensorView view;
    view.name = name;
    MAGIST3R_REQUIRE(entry["dtype"].is_string(), where, ": dtype is not a string");
    const std::string dtype = entry["dtype"].get<std::string>();
    MAGIST3R_REQUIRE(ParseDtype(dtype, &view.dtype), where, ": unsupported dtype '", dtype,
                     "' (supported: F32 F16 BF16 F64 I64 I32 U8)");
    MAGIST3R_REQUIRE(entry["shape"].is_array(), where, ": shape is not an array");
    // Checked arithmetic: the element count and byte size come from the file
    // and must not wrap (a wrapped product could pass the size check below).
    std::uint64_t expected = SafetensorsDtypeSize(view.dtype);
    bool overflow = false;
    for (const auto& d : entry["shape"]) {
      MAGIST3R_REQUIRE(d.is_number_integer() && (d.is_number_unsigned() || d.get<std::int64_t>() >= 0) &&
                           d.get<std::uint64_t>() <= static_cast<std::uint64_t>(
                                                         std::numeric_limits<std::int64_t>::max()),
                       where, ": shape has a bad dimension ", d.dump());
      const std::uint64_t dim = d.get<std::uint64_t>();
      overflow = overflow || __builtin_mul_overflow(expected, dim, &expected);
      view.shape.push_back(static_cast<std::int64_t>(dim));
    }
    MAGIST3R_REQUIRE(!overflow && expected <= static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()),
                     where, ": shape ", ShapeToString(view.shape), " of ", dtype,
                     " has more bytes than any file can hold (corrupt header)");
    const auto& offsets = entry["data_offsets"];
    MAGIST3R_REQUIRE(offsets.is_array() && offsets.size() == 2 && offsets[0].is_number_unsigned() &&
                         offsets[1].is_number_unsigned(),
                     where, ": data_offsets must be two non-negative integers");
    const std::uint64_t begin = offsets[0].get<std::uint64_t>();
    const std::uint64_t end = offsets[1].get<std::uint64_t>();
    MAGIST3R_REQUIRE(begin <= end, where, ": data_offsets [", begin, ", ", end, "] are reversed");
    MAGIST3R_REQUIRE(end <= data_size, where, ": data [", begin, ", ", end,
                     ") runs past the end of the file (", data_size, " data bytes; truncated file?)");
    MAGIST3R_REQUIRE(end - begin == expected, where, ": ", end - begin, " bytes for shape ",
                     ShapeToString(view.shape), " of ", dtype, ", expected ", expected);
    view.data = data_start + begin;
    view.num_bytes = static_cast<std::size_t>(end - begin);
    file->tensors_.emplace(name, std::move(view));
  }
  return file;
}

SafetensorsFile::~SafetensorsFile() {
  if (map_ != nullptr) ::munmap(map_, map_size_);
}

std::vector<std::string> SafetensorsFile::Names() const {
  std::vector<std::string> names;
  names.reserve(tensors_.size());
  for (const auto& [name, view] : tensors_) names.push_back(name);
  return names;
}

const TensorView& SafetensorsFile::Get(const std::string& name) const {
  auto it = tensors_.find(name);
  MAGIST3R_REQUIRE(it != tensors_.end(), "safetensors file ", path_, ": no tensor '", name, "'");
  return it->second;
}

const TensorView& SafetensorsFile::Get(const std::string& name,
                                       const std::vector<std::int64_t>& shape) const {
  const TensorView& view = Get(name);
  MAGIST3R_REQUIRE(view.shape == shape, "safetensors file ", path_, ": tensor '", name, "' has shape ",
                   ShapeToString(view.shape), ", expected ", ShapeToString(shape));
  return view;
}

void SafetensorsWriter::Add(const std::string& name, SafetensorsDtype dtype,
                            const std::vector<std::int64_t>& shape, const void* data,
                            std::size_t num_bytes) {
  MAGIST3R_REQUIRE(!name.empty() && name != "__metadata__", "bad safetensors tensor name '", name, "'");
  MAGIST3R_REQUIRE(tensors_.count(name) == 0, "safetensors writer: tensor '", name, "' added twice");
  std::int64_t n = 1;
  for (auto d : shape) {
    MAGIST3R_REQUIRE(d >= 0, "safetensors writer: tensor '", name, "' has a negative dimension");
    n *= d;
  }
  MAGIST3R_REQUIRE(static_cast<std::size_t>(n) * SafetensorsDtypeSize(dtype) == num_bytes,
                   "safetensors writer: tensor '", name, "' has ", num_bytes, " bytes for shape ",
                   ShapeToString(shape));
  Entry e{dtype, shape, {}};
  e.bytes.resize(num_bytes);
  if (num_bytes) std::memcpy(e.bytes.data(), data, num_bytes);
  tensors_.emplace(name, std::move(e));
}

void SafetensorsWriter::AddF32(const std::string& name, const std::vector<std::int64_t>& shape,
                               const float* data) {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  Add(name, SafetensorsDtype::kF32, shape, data, static_cast<std::size_t>(std::max<std::int64_t>(n, 0)) * 4);
}

void SafetensorsWriter::AddF32(const std::string& name, const std::vector<std::int64_t>& shape,
                               const std::vector<float>& data) {
  Add(name, SafetensorsDtype::kF32, shape, data.data(), data.size() * 4);
}

void SafetensorsWriter::AddI64(const std::string& name, const std::vector<std::int64_t>& shape,
                               const std::vector<std::int64_t>& data) {
  Add(name, SafetensorsDtype::kI64, shape, data.data(), data.size() * 8);
}

void SafetensorsWriter::AddI32(const std::string& name, const std::vector<std::int64_t>& shape,
                               const std::vector<std::int32_t>& data) {
  Add(name, SafetensorsDtype::kI32, shape, data.data(), data.size() * 4);
}

void SafetensorsWriter::Write(const std::string& path) const {
  nlohmann::json header = nlohmann::json::object();
  if (!metadata_.empty()) {
    nlohmann::json meta = nlohmann::json::object();
    for (const auto& [k, v] : metadata_) meta[k] = v;
    header["__metadata__"] = meta;
  }
  std::uint64_t offset = 0;
  for (const auto& [name, e] : tensors_) {
    header[name] = {{"dtype", SafetensorsDtypeName(e.dtype)},
                    {"shape", e.shape},
                    {"data_offsets", {offset, offset + e.bytes.size()}}};
    offset += e.bytes.size();
  }
  std::string text = header.dump();
  while (text.size() % 8 != 0) text.push_back(' ');
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  MAGIST3R_REQUIRE(out.good(), "cannot write safetensors file ", path);
  const std::uint64_t len = text.size();
  out.write(reinterpret_cast<const char*>(&len), 8);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  for (const auto& [name, e] : tensors_)
    out.write(reinterpret_cast<const char*>(e.bytes.data()), static_cast<std::streamsize>(e.bytes.size()));
  out.close();
  MAGIST3R_REQUIRE(!out.fail(), "error while writing safetensors file ", path, " (disk full?)");
}

}  // namespace magist3r
