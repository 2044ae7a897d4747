// Joint extraction: assembly in, kinetic model out.
//
// Contacts (gpu/) are split into smooth patches and read on the Gauss map; cylinder patches give an
// axis refined by a least-squares cylinder fit, plane patches a sliding direction. Each candidate axis
// is then tried by motion: the child link is moved along and about it, a few tolerances each way,
// against the parts of the link it joins, and the motions that do not penetrate deeper than in the
// given pose decide the type (MODEL.md, "Reading the geometry").
#pragma once

#include "kx/fit/geometry.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/mesh.h"
#include "kx/model/model.h"
#include "kx/model/table.h"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace kx::fit {

struct ExtractOptions {
  double tolerance = 0;                 ///< contact tolerance, model units; <= 0: CLI.md's default
  std::vector<std::string> base;        ///< parts that stay put (fixed to the ground and to each other)
  gpu::Backend backend = gpu::Backend::Auto;
  double step_tolerances = 4;           ///< trial-motion step, in tolerances (must exceed 1)
  double patch_angle_deg = 25;          ///< adjacent contact triangles further apart than this start a new patch
  double coaxial_deg = 3;               ///< cylinder patches within this angle are one axis (one shaft, two lugs)
  bool keep_fasteners = false;          ///< read bolts, nuts, washers as the geometry says (MODEL.md "Fasteners hold")
  bool limits = true;                   ///< sweep every joint for its limits (MODEL.md "limits")
  int limit_max_steps = 64;             ///< coarse steps of a sweep at most, each way (the bisection comes after)
  /// Every trial motion's deepest point, free ones included (ExtractResult::Trial::depth), as `kinex
  /// explain` shows them; without it a free trial's depth is not looked up (it is 0), which saves time.
  bool trial_depths = false;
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

/// The kinetic model of an assembly. Throws InputError when a --base part does not exist.
ExtractResult extract(const Assembly& a, const ExtractOptions& opt = {});
/// The same through any geometry (a mesh's, a point cloud's); opt.backend is the geometry's business.
ExtractResult extract(Geometry& g, const ExtractOptions& opt = {});

}  // namespace kx::fit
