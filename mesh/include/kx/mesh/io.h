// Reading assemblies and writing meshes.
#pragma once

#include "kx/mesh/mesh.h"

#include <string>

namespace kx {

struct ReadOptions {
  /// mm | m | in: declares the unit, nothing is converted. Empty (the default): not stated, so mm, or a
  /// STEP file's own unit. A STEP file's own unit wins; a stated unit that differs from it is a warning.
  std::string units;
  /// The contact tolerance the assembly will be read at (<= 0: CLI.md's default, from the bounding box).
  /// Only a B-rep input uses it: its tessellation's chordal deviation is at most a quarter of it.
  double tolerance = 0;
};

/// Reads an assembly: a folder of part files (STL ASCII/binary, OBJ, PLY, OFF; one part per file,
/// named after its stem), one multi-object OBJ (one part per `o`/`g` group) or a STEP file (.step,
/// .stp: one part per solid instance, named by the path of instance and product names, with the B-rep
/// face of every triangle). Every part is checked
/// (see check.h) and repaired where that is safe; warnings land in Assembly::warnings.
/// Throws InputError naming the file and the problem; UsageError for an invalid unit.
Assembly read_assembly(const std::string& path, const ReadOptions& opt = {});

/// Reads one mesh file as a single part (all groups of an OBJ together). Unchecked.
Part read_mesh_file(const std::string& path);

/// Writes binary STL (float32), atomically. Throws InputError on I/O failure.
void write_stl(const std::string& path, const Vertices& V, const Faces& F, const std::string& header = "kinex");

/// True for the extensions read_assembly takes as mesh parts (.stl .obj .ply .off, any case).
bool is_mesh_file(const std::string& path);

/// True for the extensions read as STEP assemblies (.step .stp, any case).
bool is_step_file(const std::string& path);

}  // namespace kx
