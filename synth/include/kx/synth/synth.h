// Mechanisms with known joints, for tests and benchmarks.
//
// Each mechanism is built in a local frame, then placed in a random rigid pose; its true kinetic model
// is transformed with it. Mating surfaces are coincident but tessellated independently (different
// segment counts and phases), with vertices on every sharp edge, as CAD exporters write them.
#pragma once

#include "kx/mesh/mesh.h"
#include "kx/model/model.h"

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

/// Names accepted by make(): revolute, cylindrical, dshaft, channel, captured, clearance, servo, stop,
/// rest, press, chain, scene.
/// - servo: a servo (body, output horn: a flat ring with four screw holes, a slot and a short boss; idler
///   ring and boss on the opposite face) wrapped by a yoke, a U bracket whose two cheeks lie flat on the
///   rings and whose non-round holes touch the bosses over part of their arc. One revolute joint, servo
///   the parent, yoke the child, radius the horn ring's, axis point the horn ring face's centre.
/// - stop: servo with its yoke at a stop (a block on the servo against the yoke's cheek edge): revolute,
///   and the stop in truth's stops.
/// - rest: servo with its yoke, and a lever on a pin of the servo lying flat on the yoke's cheek: two
///   revolute joints from the servo, the lever-yoke contact a stop.
/// - press: a box pressed 0.3 mm into its housing's pocket walls, seated on the pocket floor: one link.
/// - chain: a four-joint arm of servo joints with random joint angles: the base (a plate with a housing
///   into which the first servo is pressed), three arms and a hand at its stop; one arm rests on the base
///   plate. Stops in truth's stops.
std::vector<std::string> kinds();

/// Builds one mechanism (or `scene`: several mechanisms apart from one another). Throws UsageError on an
/// unknown kind.
Scene make(const std::string& kind, const Options& opt);

/// Writes one binary STL per part and `truth.json` (kinex-model/1) into dir (created if needed).
void write_scene(const Scene& s, const std::string& dir);

}  // namespace kx::synth
