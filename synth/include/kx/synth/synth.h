// Mechanisms with known joints, for tests and benchmarks.
//
// Each mechanism is built in a local frame, then placed in a random rigid pose; its true kinetic model
// is transformed with it. Mating surfaces are coincident but tessellated independently (different
// segment counts and phases), with vertices on every sharp edge, as CAD exporters write them.
#pragma once

#include "kx/core/assembly.h"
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
/// rest, press, chain, lever, hinge, pocket, endstop, endstops, loosepin, tube, bolted, bolted_anon, horn,
/// backmount, coarse_revolute, coarse_servo, lying, play, enclosed, arm, arm_links, pocket_links, scene.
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
/// - lever: a lever on a headed pin lying on a base plate between two stop blocks: revolute, both limits
///   blocked by the base.
/// - hinge: two leaves on leaf_a's headed pin, each a thick knuckle plate through the axis in one half of
///   the height and a thin leaf in the other, opened 100 to 260 degrees: revolute, both limits where a
///   leaf's inner edge meets the other's face (blocked by leaf_a).
/// The cases of CAD exports with one file per part (truth has no `rigid` list: parts that are rigid
/// together share a link, and each kind below says why):
/// - pocket: a box servo body seated in a five-sided pocket of its bracket (five faces on the body's,
///   open on the horn side, the opposite side or the horn end, drawn), its horn ring (a flat ring with
///   a boss) under an arm whose bore holds the boss: bracket and servo one link (seated), one revolute
///   joint to the arm about the horn axis, servo and arm its contact.
/// - backmount: the pocket's servo body with its back face on a bracket plate (screw holes in both, the
///   screws left out) round a boss ring flush with that face inside a groove, its horn ring under an arm:
///   the ring on the bracket and the horn turn about one line, so bracket and servo are one link (held by
///   the back face), one revolute joint to the arm about the horn axis, servo and arm its contact.
/// - endstop: a carriage wrapping a rail (top and both sides), its end face on the rail's end flange:
///   prismatic, limits 0 (blocked by rail) and the rail's length (contact ends); the flange a stop.
/// - endstops: the rail with a flange at each end, the carriage at the low end, the high end or between:
///   both limits blocked by rail; a stop where it touches a flange.
/// - loosepin: a link on a plain pin (no shoulder or head) pressed 0.1 mm into a blind bore of a bracket,
///   the link on the bracket's face, the pin's end flush with the link's top face or inside it: bracket
///   and pin one link (press), a revolute joint to the link, pin and link its contact.
/// - tube: a tube on a rod 4 to 6 times its length: cylindrical, slide limits where contact ends.
/// - bolted: bracket_1 held on a plate by two bolts (hexagon heads, nuts under the plate, washers or
///   none under each), bracket_2 held by a rod through it and the plate with a nut at each end; tight or
///   clearance holes; nuts' bores touching the shafts all round: one link, no joint.
/// - bolted_anon: bolted with the parts named p1, p2, ... (same order and geometry).
/// - coarse_revolute, coarse_servo: revolute and servo as coarse exports: bores (the servo's boss holes'
///   arcs) at 1.35 to 1.9 times kinex's default tolerance of chordal error, shafts and bosses at 0.55 to
///   1.9 times, so that vertices poke into the other part by more than the tolerance. Truth as the fine
///   kind's for the same seed (the same dimensions and pose).
/// - lying: an arm on a shaft in a blind bore of its base, its plate on the base's face and a foot at 50
///   to 100 mm from the axis lying on the base's floor: revolute, lower limit 0 and upper where the foot
///   swung round meets the base again (both blocked by base); the resting contact a stop.
/// - play: a case standing on its round boss on a bracket's plate, between two walls of the bracket 0.1 to
///   0.3 mm clear of its long sides: the boss reads as a bearing, the turn is blocked a degree or two each
///   way by the walls: one link (rigid, blocked), no joint.
/// - enclosed: a block floating in a housing's cavity (0.1 to 0.3 mm clear all round) under an inward lip
///   whose opening is smaller than the block: both isolated, one link (the block merged into the housing).
/// - arm: four revolute joints with parallel axes at random angles: a base (a plate, a flanged pocket
///   bracket bolted to it with bolts, washers and nuts, a box servo seated in it); arm_1 on the servo's
///   horn ring, carrying a second seated servo and resting on the plate with a foot 50 to 100 mm from its
///   axis (a stop); arm_2 on that servo's horn, holding a plain pin pressed into it; arm_3 on the pin
///   (a loose pin, no shoulder), carrying a third seated servo; arm_4 on its horn. Links: base, arm_1
///   (with servo_2), arm_2 (with the pin), arm_3 (with servo_3), arm_4.
/// - arm_links, pocket_links: arm and pocket as a robot's link meshes are exported, one file per link:
///   each link's parts one part named after the link, their bodies one mesh (each body closed, touching
///   the others where the parts touched: a servo case on its pocket's faces, bolts in their holes). The
///   same joints between the links, the contact parts and stops by link.
std::vector<std::string> kinds();

/// Builds one mechanism (or `scene`: several mechanisms apart from one another). Throws UsageError on an
/// unknown kind.
Scene make(const std::string& kind, const Options& opt);

/// Writes one binary STL per part and `truth.json` (kinex-model/1) into dir (created if needed).
void write_scene(const Scene& s, const std::string& dir);

}  // namespace kx::synth
