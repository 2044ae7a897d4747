// Reading assemblies and writing meshes.
#pragma once

#include "kx/mesh/mesh.h"

#include <string>

namespace kx {

struct ReadOptions {
  std::string units = "mm";  ///< mm | m | in: declares the unit, nothing is converted
};

/// Reads an assembly: a folder of part files (STL ASCII/binary, OBJ, PLY, OFF; one part per file,
/// named after its stem) or one multi-object OBJ (one part per `o`/`g` group). Every part is checked
/// (see check.h) and repaired where that is safe; warnings land in Assembly::warnings.
/// Throws InputError naming the file and the problem; UsageError for an invalid unit.
Assembly read_assembly(const std::string& path, const ReadOptions& opt = {});

/// Reads one mesh file as a single part (all groups of an OBJ together). Unchecked.
Part read_mesh_file(const std::string& path);

/// Writes binary STL (float32), atomically. Throws InputError on I/O failure.
void write_stl(const std::string& path, const Vertices& V, const Faces& F, const std::string& header = "kinex");

/// True for the extensions read_assembly takes as mesh parts (.stl .obj .ply .off, any case).
bool is_mesh_file(const std::string& path);

}  // namespace kx
