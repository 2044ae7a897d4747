// kx_bench_real: every real assembly with a truth file against that truth.
//
//   kx_bench_real [ROOT] [--backend auto|opencl|cpu]
//
// ROOT defaults to ../shared/data/real beside the source tree. Every folder under it with a
// ground_truth_joints.json is run (a NopSCADlib truth covers the subfolders that hold its parts; a STEP-layout
// truth the STEP files beside it), as its README asks (tests/util/real_truth.h: run_spec), and its joints are
// matched to the truth's by the parts on each side. One markdown row each: joints right / total (type, axis
// within 0.1° and 0.1 mm), wrong types, missed and extra joints, the worst angle and offset (of the true axis
// point from the reported line, mm), seconds, verdict (pass: every joint right, no extra joint, every truth
// link's parts in one link, and the parts the README says touch nothing isolated at the default tolerance).
// The reasons for each failure follow the table. Exit 0 when every row passes, 1 otherwise.
#include "real_truth.h"

#include "kx/gpu/contacts.h"

#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Small values in scientific notation, larger ones plainly.
std::string err(double v) {
  if (v == 0) return "0";
  return std::abs(v) < 1e-3 ? fmt("%.1e", v) : fmt("%.4f", v);
}

std::string describe(const kx::Model& m, const kx::ModelJoint& j) {
  std::string s = kx::to_string(j.type);
  s.append(" ").append(kxr::join(kxr::link_parts(m, j.child), "+")).append(" on ").append(kxr::join(kxr::link_parts(m, j.parent), "+"));
  if (j.needs_check) s.append(", needs_check");
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string root = std::string(KX_BENCH_SHARED) + "/data/real", backend = "cpu";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--backend" && i + 1 < argc) {
      backend = argv[++i];
    } else if (!a.empty() && a[0] != '-') {
      root = a;
    } else {
      std::fprintf(stderr, "usage: kx_bench_real [ROOT] [--backend auto|opencl|cpu]\n");
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  try {
    const auto be = kx::gpu::parse_backend(backend);
    const auto inputs = kxr::find_inputs(root);
    if (inputs.empty()) {
      std::printf("## Real assemblies: skipped (%s: no truth files)\n", root.c_str());
      return 0;
    }
    std::printf("## Real assemblies (%s), backend %s; right: type, axis within %g° and %g mm\n\n",
                kxr::fs::path(root).lexically_normal().string().c_str(), backend.c_str(), kxr::kMaxAngleDeg, kxr::kMaxOffsetMm);
    std::printf("| assembly | joints right | wrong types | missed | extra | worst angle ° | worst offset mm | seconds | verdict |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---|\n");
    std::vector<std::string> notes;
    int passed = 0, ran = 0;
    for (const auto& in : inputs) {
      std::fprintf(stderr, "%s ...\n", in.name.c_str());
      const kxr::Outcome o = kxr::run(in, be);
      if (!o.skipped.empty()) {
        std::printf("| %s | – | – | – | – | – | – | – | skipped |\n", in.name.c_str());
        notes.push_back(in.name + ": " + o.skipped);
        continue;
      }
      ++ran;
      if (!o.error.empty()) {
        std::printf("| %s | – | – | – | – | – | – | – | FAIL (error) |\n", in.name.c_str());
        notes.push_back(in.name + ": " + o.error);
        continue;
      }
      const kxr::Score& s = o.score;
      const bool matched = s.missed < static_cast<int>(s.joints.size());
      std::printf("| %s | %d / %zu | %d | %d | %zu | %s | %s | %.2f | %s |\n", in.name.c_str(), s.right, s.joints.size(), s.wrong_types,
                  s.missed, s.extra.size(), matched ? err(s.worst_angle).c_str() : "–",
                  matched ? err(s.worst_offset).c_str() : "–", o.seconds, s.pass() ? "pass" : "FAIL");
      if (s.pass()) ++passed;
      const kx::Model& m = o.result.model;
      for (const auto& n : o.notes) notes.push_back(in.name + ": " + n);
      for (const auto& js : s.joints) {
        std::string what = js.truth->type + " " + js.truth->name;
        if (!js.got) {
          notes.push_back(in.name + ": missed " + what);
        } else if (!js.right) {
          std::string n = in.name + ": " + what + ": got " + describe(m, *js.got);
          n.append(", angle ").append(err(js.angle_deg)).append("°");
          if (js.truth->type != "prismatic") n.append(", offset ").append(err(js.offset_mm)).append(" mm");
          if (!js.type_ok) n.append(": ").append(js.got->reason);
          notes.push_back(n);
        }
      }
      for (const auto* j : s.extra) notes.push_back(in.name + ": extra " + describe(m, *j) + ": " + j->reason);
      for (const auto& l : s.split) notes.push_back(in.name + ": truth link " + l + " split over several links");
      for (const auto& l : s.joined) notes.push_back(in.name + ": truth links " + l + " in one link");
      for (const auto& p : s.not_isolated) notes.push_back(in.name + ": " + p + " touches something at the default tolerance");
      for (const auto& p : m.isolated) notes.push_back(in.name + ": isolated " + p);
      for (const auto& u : m.unresolved) notes.push_back(in.name + ": unresolved " + kxr::join(kxr::PartSet(u.parts.begin(), u.parts.end()), "+") + ": " + u.reason);
    }
    if (!notes.empty()) {
      std::printf("\nNotes:\n");
      for (const auto& n : notes) std::printf("- %s\n", n.c_str());
    }
    std::printf("\nVerdict: %d / %d run pass%s\n", passed, ran, passed == ran ? "" : " (target NOT met)");
    return passed == ran ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_real: %s\n", e.what());
    return 3;
  }
}
