#include "magist3r/io/safetensors.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("magist3r_st_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

// Writes a raw safetensors file from a header text and data bytes.
void WriteRaw(const std::string& path, const std::string& header, const std::string& data,
              std::uint64_t header_len_override = 0) {
  std::ofstream out(path, std::ios::binary);
  std::uint64_t len = header_len_override ? header_len_override : header.size();
  out.write(reinterpret_cast<const char*>(&len), 8);
  out << header << data;
}

std::string ErrorOf(const std::string& path) {
  try {
    SafetensorsFile::Open(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Safetensors, WriteReadRoundTrip) {
  const std::string path = TempPath("roundtrip.safetensors");
  SafetensorsWriter writer;
  writer.AddF32("b.x", {2, 3}, std::vector<float>{1, 2, 3, 4, 5, -6.5f});
  writer.AddF32("a", {}, std::vector<float>{42});
  writer.AddI64("idx", {3}, {7, -1, 1LL << 40});
  writer.AddI32("small", {2}, {3, -4});
  writer.SetMetadata("format", "pt");
  writer.Write(path);

  auto file = SafetensorsFile::Open(path);
  EXPECT_EQ(file->Names(), (std::vector<std::string>{"a", "b.x", "idx", "small"}));
  EXPECT_EQ(file->metadata().at("format"), "pt");
  const TensorView& b = file->Get("b.x", {2, 3});
  EXPECT_EQ(b.dtype, SafetensorsDtype::kF32);
  EXPECT_EQ(b.numel(), 6);
  EXPECT_EQ(b.ToFloat(), (std::vector<float>{1, 2, 3, 4, 5, -6.5f}));
  EXPECT_EQ(file->Get("a").ToFloat(), std::vector<float>{42});
  EXPECT_TRUE(file->Get("a").shape.empty());
  EXPECT_EQ(file->Get("idx").ToInt64(), (std::vector<std::int64_t>{7, -1, 1LL << 40}));
  EXPECT_EQ(file->Get("small").ToInt64(), (std::vector<std::int64_t>{3, -4}));
  EXPECT_EQ(file->Get("small").ToFloat(), (std::vector<float>{3, -4}));
  // The header is padded to 8 bytes so that the data starts aligned.
  std::ifstream in(path, std::ios::binary);
  std::uint64_t len = 0;
  in.read(reinterpret_cast<char*>(&len), 8);
  EXPECT_EQ(len % 8, 0u);
  std::filesystem::remove(path);
}

TEST(Safetensors, HalfAndBFloat16ConvertToFloat) {
  // F16: 1.0 = 0x3c00, -2.0 = 0xc000, 0.5 = 0x3800, smallest subnormal 0x0001 = 2^-24.
  // BF16: 1.0 = 0x3f80, -3.0 = 0xc040, 1e38-ish = 0x7e96.
  const std::uint16_t f16[4] = {0x3c00, 0xc000, 0x3800, 0x0001};
  const std::uint16_t bf16[3] = {0x3f80, 0xc040, 0x7f80};
  std::string data(reinterpret_cast<const char*>(f16), 8);
  data.append(reinterpret_cast<const char*>(bf16), 6);
  const std::string header =
      R"({"h":{"dtype":"F16","shape":[2,2],"data_offsets":[0,8]},)"
      R"("b":{"dtype":"BF16","shape":[3],"data_offsets":[8,14]}})";
  const std::string path = TempPath("half.safetensors");
  WriteRaw(path, header, data);
  auto file = SafetensorsFile::Open(path);
  const auto h = file->Get("h").ToFloat();
  EXPECT_EQ(h[0], 1.0f);
  EXPECT_EQ(h[1], -2.0f);
  EXPECT_EQ(h[2], 0.5f);
  EXPECT_FLOAT_EQ(h[3], std::ldexp(1.0f, -24));
  const auto b = file->Get("b").ToFloat();
  EXPECT_EQ(b[0], 1.0f);
  EXPECT_EQ(b[1], -3.0f);
  EXPECT_TRUE(std::isinf(b[2]));
  EXPECT_EQ(HalfToFloat(0x7bff), 65504.0f);
  std::filesystem::remove(path);
}

TEST(Safetensors, ErrorsNameTheFile) {
  const std::string missing = TempPath("missing.safetensors");
  EXPECT_THAT(ErrorOf(missing), HasSubstr(missing));

  const std::string tiny = TempPath("tiny.safetensors");
  { std::ofstream(tiny) << "abc"; }
  EXPECT_THAT(ErrorOf(tiny), HasSubstr("truncated"));
  EXPECT_THAT(ErrorOf(tiny), HasSubstr(tiny));

  const std::string text = TempPath("text.safetensors");
  { std::ofstream(text) << "this is not a safetensors file at all"; }
  EXPECT_THAT(ErrorOf(text), HasSubstr(text));

  const std::string badlen = TempPath("badlen.safetensors");
  WriteRaw(badlen, "{}", "", 1000);
  EXPECT_THAT(ErrorOf(badlen), HasSubstr("header length 1000"));

  const std::string magic = TempPath("magic.safetensors");
  WriteRaw(magic, "[1,2,3]", "");
  EXPECT_THAT(ErrorOf(magic), HasSubstr("not a JSON object"));

  const std::string json = TempPath("json.safetensors");
  WriteRaw(json, "{\"a\": ", "");
  EXPECT_THAT(ErrorOf(json), HasSubstr("corrupt JSON header"));

  const std::string dtype = TempPath("dtype.safetensors");
  WriteRaw(dtype, R"({"x":{"dtype":"C64","shape":[1],"data_offsets":[0,8]}})", std::string(8, '\0'));
  EXPECT_THAT(ErrorOf(dtype), HasSubstr("unsupported dtype 'C64'"));
  EXPECT_THAT(ErrorOf(dtype), HasSubstr("tensor 'x'"));

  const std::string truncated = TempPath("truncated.safetensors");
  WriteRaw(truncated, R"({"x":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}})", std::string(8, '\0'));
  EXPECT_THAT(ErrorOf(truncated), HasSubstr("runs past the end"));

  const std::string size = TempPath("size.safetensors");
  WriteRaw(size, R"({"x":{"dtype":"F32","shape":[3],"data_offsets":[0,16]}})", std::string(16, '\0'));
  EXPECT_THAT(ErrorOf(size), HasSubstr("expected 12"));

  SafetensorsWriter writer;
  writer.AddF32("x", {1}, std::vector<float>{1});
  const std::string ok = TempPath("ok.safetensors");
  writer.Write(ok);
  auto file = SafetensorsFile::Open(ok);
  try {
    file->Get("y");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no tensor 'y'"));
    EXPECT_THAT(e.what(), HasSubstr(ok));
  }
  try {
    file->Get("x", {2});
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("has shape [1], expected [2]"));
  }
  EXPECT_THROW(writer.AddF32("x", {1}, std::vector<float>{1}), Error);
  EXPECT_THROW(writer.AddF32("z", {2}, std::vector<float>{1}), Error);
  for (const auto& p : {tiny, text, badlen, magic, json, dtype, truncated, size, ok})
    std::filesystem::remove(p);
}

// Sizes from the file are checked without wrapping: every shape whose byte
// count overflows 64 bits is refused, whatever the data offsets say.
TEST(Safetensors, ShapesWhoseSizeOverflowsAreRefused) {
  struct Case {
    const char* shape;
    const char* dtype;
  };
  // 2^62 * 4 * 4 bytes = 2^66 wraps to 0 = the data size of [0, 0].
  const Case cases[] = {{"[4611686018427387904,4]", "F32"},
                        {"[4294967296,4294967296]", "U8"},
                        {"[9223372036854775807,2]", "F16"},
                        {"[3074457345618258603,3]", "F64"},
                        {"[18446744073709551615]", "U8"}};
  const std::string path = TempPath("overflow.safetensors");
  for (const Case& c : cases) {
    WriteRaw(path, std::string(R"({"x":{"dtype":")") + c.dtype + R"(","shape":)" + c.shape +
                       R"(,"data_offsets":[0,0]}})",
             "");
    const std::string e = ErrorOf(path);
    EXPECT_THAT(e, HasSubstr(path)) << c.shape;
    EXPECT_THAT(e, HasSubstr("tensor 'x'")) << c.shape;
  }
  std::filesystem::remove(path);
}

TEST(Safetensors, RefusesAFifo) {
  const std::string fifo = TempPath("fifo.safetensors");
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THAT(ErrorOf(fifo), HasSubstr("not a regular file"));  // returns: does not block
  EXPECT_THAT(ErrorOf("/dev/zero"), HasSubstr("not a regular file"));
  std::filesystem::remove(fifo);
}

TEST(Safetensors, ReadsTheParityVectors) {
  // Made by scripts/make_vggt_vectors.py (data/vggt/README.md).
  const std::string path = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/dev.safetensors";
  auto file = SafetensorsFile::Open(path);
  const TensorView& images = file->Get("in.case0.images", {3, 3, 42, 70});
  const auto values = images.ToFloat();
  float lo = 1e9f, hi = -1e9f;
  for (float v : values) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_GE(lo, 0.0f);
  EXPECT_LE(hi, 1.0f);
  EXPECT_TRUE(file->metadata().count("json"));
}

}  // namespace
}  // namespace magist3r
