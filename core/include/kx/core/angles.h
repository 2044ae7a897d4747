// Degrees and radians: one name for each direction of the conversion.
#pragma once

#include <numbers>

namespace kx {

inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;  ///< radians = degrees * kRadPerDeg
inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;  ///< degrees = radians * kDegPerRad

}  // namespace kx
