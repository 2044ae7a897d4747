// The PLY and OFF checks that run before OpenMesh reads a file: on arbitrary bytes they accept or throw
// InputError, in bounded time and memory; nothing else.
#include "parse.h"

#include "kx/core/assembly.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    kx::detail::check_ply_header(bytes, "fuzz.ply");
  } catch (const kx::InputError&) {
  }
  try {
    kx::detail::check_off_header(bytes, "fuzz.off");
  } catch (const kx::InputError&) {
  }
  return 0;
}
