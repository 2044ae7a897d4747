// Reading an extraction's input, whichever kind it is: a mesh assembly or per-part point clouds.
#pragma once

#include "kx/fit/extract.h"
#include "kx/mesh/mesh.h"

#include <string>
#include <utility>
#include <vector>

namespace kx::cli {

struct Extracted {
  fit::ExtractResult result;
  Assembly mesh;       ///< the mesh assembly read (empty for point clouds)
  bool cloud = false;  ///< the input was point clouds
  double read_seconds = 0;  ///< reading and checking the input (a STEP file's tessellation included)
};

/// The extract log line's tail: each stage's wall time, seconds ("read 0.31, trees 0.2, ..., write 0.01").
std::string phase_times(const Extracted& x, double write_seconds);

/// Reads `input` (point clouds when cloud::is_cloud_input says so, else meshes), prints the reader's
/// warnings on stderr and extracts. `meshes`: the caller will write URDF, MJCF, SDF or HTML, which need meshes (UsageError
/// for clouds, before anything is read). `units` empty: not stated (mm, or a STEP file's own unit).
Extracted extract_input(const std::string& input, const std::string& units, const fit::ExtractOptions& opt, bool meshes);

}  // namespace kx::cli
