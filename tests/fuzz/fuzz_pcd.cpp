// The point-cloud checks that run before PCL reads a file (cloud/src/check.h): on arbitrary bytes they
// accept or throw InputError, in bounded time and memory; nothing else.
#include "check.h"

#include "kx/core/assembly.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    kx::cloud::detail::check_pcd(bytes, "fuzz.pcd");
  } catch (const kx::InputError&) {
  }
  (void)kx::cloud::detail::scan_ply_header(bytes);
  try {
    kx::cloud::detail::check_ply_cloud(bytes, "fuzz.ply");
  } catch (const kx::InputError&) {
  }
  return 0;
}
