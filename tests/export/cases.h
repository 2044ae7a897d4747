// Models the simulator-format tests write: every generator kind, the example fixture with its true model,
// and a hand-made model with a ball and a planar joint (no generator kind makes those).
#pragma once

#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace kxt {

struct ExportCase {
  std::string name;
  kx::Model model;
  kx::Assembly assembly;
};

inline kx::ModelJoint joint_of(const std::string& name, kx::JointType type, const std::string& parent, const std::string& child,
                               const Eigen::Vector3d& point, const Eigen::Vector3d& dir) {
  kx::ModelJoint j;
  j.name = name;
  j.type = type;
  j.parent = parent;
  j.child = child;
  j.point = point;
  j.direction = dir.normalized();
  return j;
}

inline std::vector<ExportCase> export_cases() {
  std::vector<ExportCase> out;
  for (const std::string& kind : kx::synth::kinds()) {
    kx::synth::Options o;
    o.seed = 7;
    o.resolution = 0.5;
    kx::synth::Scene s = kx::synth::make(kind, o);
    out.push_back({kind, std::move(s.truth), std::move(s.assembly)});
  }
  {
    const std::string dir = std::string(KINEX_SOURCE_DIR) + "/examples/fixture";
    ExportCase c{"fixture", kx::model_from_json(read_text(dir + "/truth.json"), dir + "/truth.json"), kx::read_assembly(dir)};
    out.push_back(std::move(c));
  }
  {
    ExportCase c{"ball_and_planar", {}, {}};
    auto add = [&](const std::string& n, double size, const Eigen::Vector3d& at) {
      c.assembly.parts.push_back(cube(n, size, at));
      c.assembly.reports.emplace_back();
      c.model.parts.push_back({n, n + ".stl", 12, -1});
      c.model.links.push_back({n, {n}});
    };
    add("base", 10, {0, 0, 0});
    add("ball", 4, {10, 3, 3});
    add("slider", 10, {0, 0, 10});
    c.model.roots = {"base"};
    c.model.joints.push_back(joint_of("base__ball", kx::JointType::Spherical, "base", "ball", {12, 5, 5}, {0, 0, 1}));
    c.model.joints.push_back(joint_of("base__slider", kx::JointType::Planar, "base", "slider", {5, 5, 10}, {0, 0, 1}));
    out.push_back(std::move(c));
  }
  return out;
}

}  // namespace kxt
