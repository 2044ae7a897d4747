// Extracting from an input, whichever kind it is (the input module's registry says which).
#pragma once

#include "kx/fit/extract.h"
#include "kx/input/input.h"

#include <string>

namespace kx::cli {

struct Extracted {
  input::Opened input;
  fit::ExtractResult result;
  /// The mesh assembly read (empty for point clouds).
  const Assembly& mesh() const;
};

/// The extract log line's tail: each stage's wall time, seconds ("read 0.31, trees 0.2, ..., write 0.01").
std::string phase_times(const Extracted& x, double write_seconds);

/// Opens `path` through input::open (its warnings and summary on stderr) and extracts.
Extracted extract_input(const std::string& path, const input::Options& in, const fit::ExtractOptions& opt);

}  // namespace kx::cli
