// Joint extraction: assembly in, kinetic model out.
//
// Contacts (gpu/) are split into smooth patches and read on the Gauss map; cylinder patches give an
// axis refined by a least-squares cylinder fit, plane patches a sliding direction. Each candidate axis
// is then tried by motion: the child link is moved along and about it, a few tolerances each way,
// against the parts of the link it joins, and the motions that do not penetrate deeper than in the
// given pose decide the type (MODEL.md, "Reading the geometry").
#pragma once

#include "kx/fit/geometry.h"
#include "kx/model/model.h"
#include "kx/model/table.h"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace kx::fit {

/// The thresholds of the rules that read a contact (README, "How a joint is read"), as the README states
/// them. Shares are of area unless said otherwise; angles in degrees.
struct ReadingRules {
  double significant_share = 0.02;  ///< patches under this share of a contact's area are left out of its reading
  double radial_cos = 0.94;         ///< a sample faces straight away from an axis within this cosine (about 20 degrees)
  double tangential_deg = 15;       ///< a sample slides on itself where its normal is within this of square to the motion
  double keep_share = 0.2;          ///< a free motion keeps the contact where this share of it slides on itself
  double pressed_share = 0.25;      ///< a contact this much interference (faces passed by more than the tolerance) is a press fit
  double pressed_by_chords_share = 0.6;  ///< on coarse curved surfaces, less interference than this is looked at again deeper down
  double flat_share = 0.75;         ///< a contact this much one plane is read for flat rings
  double rim_arc_deg = 240;         ///< a circle over this much of a turn is a rim (a cylinder patch over it, a full wall)
  double circle_arc_deg = 150;      ///< outline circles over less than this are not kept
  double rim_inside_share = 0.9;    ///< a circle with this share of its face inside it bounds the face from outside
  double ring_centring = 0.15;      ///< a face around a circle bears on it with its centroid within this share of its reach of the axis
  double face_group_deg = 10;       ///< plane patches facing the same way within this are one face group
  double min_face_share = 0.05;     ///< face groups under this share of the contact's plane area are slivers
  double face_line_deg = 20;        ///< two face groups meet on a line where they face more than this apart
  double revolved_share = 0.9;      ///< a body of revolution has this share of its surface's normals in planes through its axis
  double revolved_deg = 31;         ///< ... within this angle (a hexagon's flats stray 30 degrees)
  /// A part that touches nothing is enclosed by a link when every slide along its principal axes, both
  /// ways, is blocked by that link's parts within this many of its own largest extents (a connector
  /// floating in a servo's case): it cannot leave, so it is in that link.
  double enclosed_reach = 1.0;
  /// A revolute whose sweep turns less than this in all (degrees), blocked both ways by one link, is play
  /// in a seat or a part held by that link, not a joint (a servo case with clearance in its bracket).
  double play_deg = 5;
};

struct ExtractOptions {
  double tolerance = 0;                 ///< contact tolerance, model units; <= 0: CLI.md's default
  std::vector<std::string> base;        ///< parts that stay put (fixed to the ground and to each other)
  double step_tolerances = 4;           ///< trial-motion step, in tolerances (must exceed 1)
  double patch_angle_deg = 25;          ///< adjacent contact triangles further apart than this start a new patch
  double coaxial_deg = 3;               ///< cylinder patches within this angle are one axis (one shaft, two lugs)
  bool keep_fasteners = false;          ///< read bolts, nuts, washers as the geometry says (MODEL.md "Fasteners hold")
  bool limits = true;                   ///< sweep every joint for its limits (MODEL.md "limits")
  int limit_max_steps = 64;             ///< coarse steps of a sweep at most, each way (the bisection comes after)
  /// Every trial motion's deepest point, free ones included (ExtractResult::Trial::depth), as `kinex
  /// explain` shows them; without it a free trial's depth is not looked up (it is 0), which saves time.
  bool trial_depths = false;
  ReadingRules rules;                   ///< the reading rules' thresholds
};

struct ExtractResult {
  Model model;
  /// A cue read from a contact: what it is and how well it fits.
  struct Cue {
    std::string kind;                   ///< cylinder | ring | two_rings | planes (one per face group) | plane
    Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
    std::optional<double> radius;
    double rms = 0;
    double area = 0;                    ///< contact area behind the cue
    std::string note;
  };
  /// One trial motion: a slide or a turn, one way, by a small step, and what it did.
  struct Trial {
    std::string motion;                 ///< "slide" or "turn"
    int sign = 1;
    Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
    double step = 0;                    ///< model units (slide) or radians (turn)
    double depth = 0;                   ///< penetration increase over the pose as given, model units (free trials: only with ExtractOptions::trial_depths)
    double allowance = 0;               ///< of that, what the two parts' chordal errors account for
    std::string into;                   ///< the part it went deepest into (when blocked)
    std::optional<Eigen::Vector3d> at;  ///< where (input frame, the link moved; meshes only)
    bool blocked = false;
    double keeps = 0;                   ///< share of the contact that slides on itself in this motion
    std::optional<double> travel;       ///< a free slide: how far until the contact ends
    std::string verdict;                ///< blocked | lifts off | pulls off | free
  };
  /// What the contact between two links said, for `kinex explain`: every reading made, including those
  /// of links that later merged.
  struct Reading {
    std::vector<std::string> parts_a, parts_b;  ///< the two links' parts when it was read
    double area = 0;
    std::string surface, outcome, reason, rigid_kind;
    std::vector<Cue> cues;
    std::vector<Trial> trials;
  };
  std::vector<Reading> readings;
  std::string backend;                  ///< which backend ran the contact tests
  struct Sweep {
    std::string joint;
    bool turn = false;
    int sign = 1;                       ///< +1: towards the upper limit
    int queries = 0;                    ///< collision queries (poses) made
    bool limited = false;               ///< ended at a limit (blocked, or the contact's end)
    double seconds = 0;                 ///< wall time of this side's sweep
  };
  std::vector<Sweep> sweeps;            ///< every side of every joint motion swept for limits
  /// Wall time of each stage, seconds, in order: trees (mesh input; the OBB trees and the backend's
  /// start), contacts, patches and fits (everything the readings do but move parts), trial motions,
  /// limits (where swept).
  std::vector<std::pair<std::string, double>> phases;
  std::vector<std::string> warnings;    ///< one line each, for stderr
};

/// The kinetic model of an assembly, read through its geometry (a mesh's: gpu::extract; a point cloud's:
/// cloud::cloud_geometry). Throws InputError when a --base part does not exist.
ExtractResult extract(Geometry& g, const ExtractOptions& opt = {});

}  // namespace kx::fit
