// parse_stl on arbitrary bytes: it returns a consistent soup or throws InputError; nothing else.
#include "parse.h"

#include "kx/core/assembly.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const kx::detail::Soup s = kx::detail::parse_stl(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.stl");
    if (s.V.size() % 3 != 0 || s.F.size() % 3 != 0) __builtin_trap();
    const auto nv = static_cast<std::int64_t>(s.V.size() / 3);
    for (const std::int32_t i : s.F)
      if (i < 0 || i >= nv) __builtin_trap();
  } catch (const kx::InputError&) {
  }
  return 0;
}
