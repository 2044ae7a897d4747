// Command-line helpers shared by the benchmarks.
#pragma once

#include <sstream>
#include <string>
#include <vector>

namespace kx::bench {

// The items of a comma-separated list, in order ("a,b" -> {"a", "b"}).
inline std::vector<std::string> comma_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string k; std::getline(ss, k, ',');) out.push_back(k);
  return out;
}

}  // namespace kx::bench
