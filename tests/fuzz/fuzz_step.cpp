// read_step on arbitrary bytes (written to a file, as OpenCASCADE reads a path): an assembly whose parts
// are consistent (face ids one per triangle and in range, vertex indices in range) or InputError; nothing
// else. OpenCASCADE itself is not instrumented; what is fuzzed is kinex's side: the envelope check, the
// guards, the tree walk, the names and the tessellation's hand-over.
#include "step.h"

#include "kx/core/errors.h"

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

namespace {

const std::string& scratch() {
  static const std::string path = [] {
    const char* dir = std::getenv("TMPDIR");
    std::string p = std::string(dir && *dir ? dir : "/tmp") + "/kinex_fuzz_step_" + std::to_string(::getpid()) + ".step";
    std::atexit([] { std::remove(scratch().c_str()); });
    return p;
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = scratch();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const kx::Assembly a = kx::detail::read_step_with(path, {}, &kx_step_child_read);
    for (const kx::Part& p : a.parts) {
      if (p.face_of_triangle.size() != static_cast<std::size_t>(p.F.rows())) __builtin_trap();
      for (const std::int32_t id : p.face_of_triangle)
        if (id < 0 || static_cast<std::size_t>(id) >= p.brep_faces.size()) __builtin_trap();
      for (Eigen::Index t = 0; t < p.F.rows(); ++t)
        for (int k = 0; k < 3; ++k)
          if (p.F(t, k) < 0 || p.F(t, k) >= p.V.rows()) __builtin_trap();
      if (p.name.empty() || p.name.find('/') != std::string::npos) __builtin_trap();
    }
  } catch (const kx::InputError&) {
  }
  return 0;
}
