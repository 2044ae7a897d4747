// Welding identical positions: an open-addressing hash from exact coordinates to a vertex index.
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

namespace kx::detail {

class PointWelder {
 public:
  explicit PointWelder(std::size_t expected) {
    std::size_t cap = 16;
    while (cap < expected * 2) cap <<= 1;
    slots_.assign(cap, -1);
    mask_ = cap - 1;
    points_.reserve(expected * 3);
  }
  /// Index of the point (x, y, z), added if new. -0.0 and +0.0 are one position.
  std::int32_t insert(double x, double y, double z) {
    if (x == 0.0) x = 0.0;
    if (y == 0.0) y = 0.0;
    if (z == 0.0) z = 0.0;
    std::uint64_t bx, by, bz;
    std::memcpy(&bx, &x, 8);
    std::memcpy(&by, &y, 8);
    std::memcpy(&bz, &z, 8);
    std::uint64_t h = bx * 0x9E3779B97F4A7C15ull ^ (by + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full ^ bz * 0x165667B19E3779F9ull;
    h ^= h >> 29;
    for (std::size_t i = h & mask_;; i = (i + 1) & mask_) {
      const std::int32_t s = slots_[i];
      if (s < 0) {
        const auto id = static_cast<std::int32_t>(points_.size() / 3);
        slots_[i] = id;
        points_.push_back(x);
        points_.push_back(y);
        points_.push_back(z);
        if (points_.size() / 3 * 2 > slots_.size()) grow();
        return id;
      }
      const double* p = &points_[static_cast<std::size_t>(s) * 3];
      if (p[0] == x && p[1] == y && p[2] == z) return s;
    }
  }
  /// The distinct points, 3 doubles each, in first-seen order.
  std::vector<double>& points() { return points_; }

 private:
  void grow() {
    std::vector<std::int32_t> old;
    old.swap(slots_);
    slots_.assign(old.size() * 2, -1);
    mask_ = slots_.size() - 1;
    const std::size_t n = points_.size() / 3;
    std::vector<double> pts;
    pts.swap(points_);
    points_.reserve(pts.size() * 2);
    for (std::size_t i = 0; i < n; ++i) insert(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]);
  }
  std::vector<std::int32_t> slots_;
  std::size_t mask_ = 0;
  std::vector<double> points_;
};

}  // namespace kx::detail
