// check_part on a part built from the bytes: vertices on a small grid (so that welds, duplicates,
// degenerate and non-manifold faces are common) or raw doubles (NaN, infinities, huge values), and
// faces whose indices may fall outside. It repairs the part or throws InputError; a repaired part
// checks clean the second time.
#include "kx/mesh/check.h"

#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  kx::Part p;
  p.name = "fuzz";
  const bool raw = in.ConsumeBool();
  const int nv = in.ConsumeIntegralInRange(0, 48);
  const int nf = in.ConsumeIntegralInRange(0, 96);
  p.V.resize(nv, 3);
  for (int v = 0; v < nv; ++v)
    for (int k = 0; k < 3; ++k)
      p.V(v, k) = raw ? in.ConsumeFloatingPoint<double>() : 0.5 * in.ConsumeIntegralInRange(-4, 4);
  p.F.resize(nf, 3);
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) p.F(f, k) = in.ConsumeIntegralInRange<std::int32_t>(-1, nv);
  std::vector<std::string> warnings;
  try {
    const kx::MeshReport r = kx::check_part(p, warnings);
    if (p.F.rows() == 0 || r.faces_flipped > static_cast<std::size_t>(p.F.rows())) __builtin_trap();
    for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
      for (int k = 0; k < 3; ++k)
        if (p.F(f, k) < 0 || p.F(f, k) >= p.V.rows()) __builtin_trap();
      if (p.F(f, 0) == p.F(f, 1) || p.F(f, 1) == p.F(f, 2) || p.F(f, 0) == p.F(f, 2)) __builtin_trap();
    }
    const kx::MeshReport again = kx::check_part(p, warnings);
    if (again.degenerate_removed || again.duplicate_faces_removed || again.components != r.components) __builtin_trap();
  } catch (const kx::InputError&) {
  }
  return 0;
}
