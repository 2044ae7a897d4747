// parse_obj on arbitrary bytes: objects with faces whose indices stay inside their own vertices, or
// InputError; nothing else.
#include "parse.h"

#include "kx/core/assembly.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto objects = kx::detail::parse_obj(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.obj");
    if (objects.empty()) __builtin_trap();
    for (const auto& o : objects) {
      if (o.soup.F.empty() || o.soup.V.size() % 3 != 0 || o.soup.F.size() % 3 != 0) __builtin_trap();
      const auto nv = static_cast<std::int64_t>(o.soup.V.size() / 3);
      for (const std::int32_t i : o.soup.F)
        if (i < 0 || i >= nv) __builtin_trap();
    }
  } catch (const kx::InputError&) {
  }
  return 0;
}
