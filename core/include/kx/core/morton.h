// Morton (Z-curve) codes: points sorted by them are mostly neighbours in memory where they are neighbours
// in space.
#pragma once

#include <cstdint>

namespace kx {

/// The low 21 bits of v, two zero bits between each.
constexpr std::uint64_t morton_spread(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

/// The Morton code of the cell (x, y, z), 21 bits an axis (higher bits are dropped).
constexpr std::uint64_t morton_code(std::uint64_t x, std::uint64_t y, std::uint64_t z) {
  return morton_spread(x) | morton_spread(y) << 1 | morton_spread(z) << 2;
}

}  // namespace kx
