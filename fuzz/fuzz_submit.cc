// The map service's decoding of a remote agent's Submit: any bytes, parsed as
// a SubmitRequest and decoded with every check (net/codec.h). Decoding may
// only fail with magist3r::Error; a crash, a sanitizer report, another
// exception or a MAGIST3R_CHECK abort is a bug.
#include <cstddef>
#include <cstdint>

#include "magist3r/net/codec.h"
#include "magist3r/net/magist3r.pb.h"
#include "magist3r/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  magist3r::v1::SubmitRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  magist3r::net::DecodeLimits limits;
  limits.max_points = 100000;  // keep single inputs small
  limits.max_image_side = 512;
  try {
    magist3r::net::DecodeSubmapMessage(request, limits);
  } catch (const magist3r::Error&) {
  }
  magist3r::v1::PoseUpdate update;
  if (update.ParseFromArray(data, static_cast<int>(size))) {
    try {
      magist3r::net::DecodePoses(update);
    } catch (const magist3r::Error&) {
    }
  }
  return 0;
}
