// Mechanisms with known joints, for tests and benchmarks.
//
// Each mechanism is built in a local frame, then placed in a random rigid pose; its true kinetic model
// is transformed with it. Mating surfaces are coincident but tessellated independently (different
// segment counts and phases), with vertices on every sharp edge, as CAD exporters write them.
#pragma once

#include "kx/mesh/mesh.h"
#include "kx/mesh/model.h"

#include <cstdint>
#include <string>
#include <vector>

namespace kx::synth {

struct Options {
  std::uint64_t seed = 1;
  /// Scales every segment count (circles, grid subdivisions). 1 gives a few thousand triangles per
  /// mechanism; triangle count grows about quadratically.
  double resolution = 1.0;
  bool random_pose = true;
};

struct Scene {
  Assembly assembly;  ///< units mm, source = the kind
  Model truth;        ///< parts, links, roots and joints as MODEL.md; joints carry type, axis, radius
};

/// Names accepted by make(): revolute, cylindrical, dshaft, channel, captured, clearance, scene.
std::vector<std::string> kinds();

/// Builds one mechanism (or `scene`: several mechanisms apart from one another). Throws UsageError on an
/// unknown kind.
Scene make(const std::string& kind, const Options& opt);

/// Writes one binary STL per part and `truth.json` (kinex-model/1) into dir (created if needed).
void write_scene(const Scene& s, const std::string& dir);

}  // namespace kx::synth
