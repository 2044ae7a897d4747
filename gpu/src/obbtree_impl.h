#pragma once

#include <utility>
#include <vector>

namespace kx::gpu {

template <class Emit>
void traverse(const ObbTree& A, const ObbTree& B, const Rigid& b_in_a, double margin, Emit&& emit) {
  const auto& na = A.nodes();
  const auto& nb = B.nodes();
  std::vector<std::pair<std::int32_t, std::int32_t>> stack;
  stack.reserve(128);
  stack.emplace_back(0, 0);
  while (!stack.empty()) {
    const auto [ia, ib] = stack.back();
    stack.pop_back();
    const ObbNode& a = na[static_cast<std::size_t>(ia)];
    const ObbNode& b = nb[static_cast<std::size_t>(ib)];
    const Obb ba = a.box.unpack(), bb = b.box.unpack();
    if (!obb_overlap(ba, bb, b_in_a, margin)) continue;
    if (a.leaf() && b.leaf()) {
      emit(a, b);
      continue;
    }
    // Descend the bigger box (by its largest extent); a leaf is never split.
    const bool split_a = !a.leaf() && (b.leaf() || ba.e.maxCoeff() >= bb.e.maxCoeff());
    if (split_a) {
      stack.emplace_back(a.left(), ib);
      stack.emplace_back(a.right(), ib);
    } else {
      stack.emplace_back(ia, b.left());
      stack.emplace_back(ia, b.right());
    }
  }
}

}  // namespace kx::gpu
