// Every input kinex reads, by registry: mesh assemblies (mesh/: part files in a folder, one part file, a
// STEP file) and per-part point clouds (cloud/). Each source opens its input as the fit::Geometry that
// the extraction reads; the command line asks this module, never a reader, what an input is.
#pragma once

#include "kx/core/assembly.h"
#include "kx/fit/geometry.h"
#include "kx/gpu/contacts.h"

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace kx::input {

struct Options {
  std::string units;     ///< mm | m | in as stated; empty: not stated (mm, or a STEP file's own unit)
  double tolerance = 0;  ///< the contact tolerance (<= 0: CLI.md's default); a STEP file is tessellated at it
  gpu::Backend backend = gpu::Backend::Auto;  ///< a mesh's triangle tests
  /// The caller writes URDF, MJCF, SDF or HTML, which need meshes: a source without them refuses
  /// (UsageError) before anything is read.
  bool meshes = false;
};

/// An input opened for extraction. The geometry reads what `mesh` and `data` hold: declared after them,
/// it is destroyed before them.
struct Opened {
  std::string source;                   ///< the name of the source that read it ("meshes", "point clouds")
  std::shared_ptr<const Assembly> mesh; ///< a mesh input's parts (null for point clouds)
  std::shared_ptr<const void> data;     ///< anything else the geometry reads, kept alive with it
  std::unique_ptr<fit::Geometry> geometry;
  std::vector<std::string> warnings;    ///< the reader's, one line each, for stderr
  std::string summary;                  ///< a line for stderr about what was read (empty where none)
  /// Wall time of reading, seconds, by stage: "read" (a STEP file's tessellation and a cloud's k-d
  /// trees and normals included), then "trees" for a mesh (its OBB trees and the backend's start).
  std::vector<std::pair<std::string, double>> phases;
};

/// One kind of input. Sources are tried in the order sources() lists them; the first that accepts a path
/// reads it, and the last (meshes) accepts every path, so that its reader names what is wrong.
struct Source {
  std::string name;  ///< "point clouds"
  std::string what;  ///< what it reads, for help and messages
  bool (*accepts)(const std::string& path) = nullptr;
  /// A single file that is a whole assembly of this source (batch: its output folder is named after its
  /// stem, and a folder of such files is a batch).
  bool (*assembly_file)(const std::string& path) = nullptr;
  Opened (*open)(const std::string& path, const Options& opt) = nullptr;
};

/// Every source, in the order they are tried (mesh/src/formats.cpp lists the mesh formats themselves).
const std::vector<Source>& sources();
/// The source that reads `path`.
const Source& source_of(const std::string& path);
/// Reads `path` through its source. Throws InputError naming the file and the problem, UsageError for an
/// invalid unit or a source that cannot give what Options::meshes asks.
Opened open(const std::string& path, const Options& opt);
/// True for a single file that some source reads as a whole assembly (STL, OBJ, PLY, OFF, STEP, PCD).
bool is_assembly_file(const std::string& path);

}  // namespace kx::input
