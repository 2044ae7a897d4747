// Colours by link, shared by the writers that colour parts (MJCF, the HTML page).
#pragma once

#include <array>
#include <cstddef>

namespace kx::exporter {

/// A distinct, mid-bright colour for link number i (RGB in 0..1); the world link is never drawn.
inline std::array<double, 3> link_colour(std::size_t i) {
  static constexpr std::array<std::array<double, 3>, 10> kPalette{{{0.12, 0.47, 0.71},
                                                                   {1.00, 0.50, 0.05},
                                                                   {0.17, 0.63, 0.17},
                                                                   {0.84, 0.15, 0.16},
                                                                   {0.58, 0.40, 0.74},
                                                                   {0.55, 0.34, 0.29},
                                                                   {0.89, 0.47, 0.76},
                                                                   {0.50, 0.50, 0.50},
                                                                   {0.74, 0.74, 0.13},
                                                                   {0.09, 0.75, 0.81}}};
  return kPalette[i % kPalette.size()];
}

}  // namespace kx::exporter
