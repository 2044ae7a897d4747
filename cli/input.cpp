#include "input.h"

#include <cstdio>
#include <iostream>

namespace kx::cli {

const Assembly& Extracted::mesh() const {
  static const Assembly none;
  return input.mesh ? *input.mesh : none;
}

Extracted extract_input(const std::string& path, const input::Options& in, const fit::ExtractOptions& opt) {
  Extracted x;
  x.input = input::open(path, in);
  for (const auto& w : x.input.warnings) std::cerr << "warning: " << w << "\n";
  if (!x.input.summary.empty()) std::cerr << x.input.summary << "\n";
  x.result = fit::extract(*x.input.geometry, opt);
  for (const auto& w : x.result.warnings) std::cerr << "warning: " << w << "\n";
  return x;
}

std::string phase_times(const Extracted& x, double write_seconds) {
  std::vector<std::pair<std::string, double>> all = x.input.phases;
  all.insert(all.end(), x.result.phases.begin(), x.result.phases.end());
  all.emplace_back("write", write_seconds);
  std::string s;
  char buf[64];
  for (const auto& [name, secs] : all) {
    std::snprintf(buf, sizeof buf, "%.3g", secs);
    s += (s.empty() ? "" : ", ") + name + " " + buf;
  }
  return s;
}

}  // namespace kx::cli
