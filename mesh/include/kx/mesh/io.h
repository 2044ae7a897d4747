// Reading assemblies and writing meshes.
#pragma once

#include "kx/core/assembly.h"

#include <cstddef>
#include <string>
#include <vector>

namespace kx {

struct ReadOptions {
  /// mm | m | in: declares the unit, nothing is converted. Empty (the default): not stated, so mm, or a
  /// STEP file's own unit. A STEP file's own unit wins; a stated unit that differs from it is a warning.
  std::string units;
  /// The contact tolerance the assembly will be read at (<= 0: CLI.md's default, from the bounding box).
  /// Only a B-rep input uses it: its tessellation's chordal deviation is at most a quarter of it.
  double tolerance = 0;
  /// Threads a B-rep input is tessellated on (one solid, or one group of solids sharing faces or edges, at
  /// a time each): 0 (the default) as many as the process may run on, 1 serial. The triangles are the same.
  std::size_t threads = 0;
};

/// One node of a STEP file's assembly tree: a product, as its instance places it. Names are untrusted
/// text made file-safe as part names are (safe_file_name); "" where the file gives none.
struct StepNode {
  std::string name;     ///< the instance's name, else its product's (a root: the product's)
  std::string product;  ///< the product's name
  bool assembly = false;
  std::vector<StepNode> children;   ///< an assembly's instances, in the file's order
  std::vector<std::size_t> solids;  ///< a part's solids: indices into Assembly::parts
};

/// A STEP file's assembly tree, as read_assembly walks it for its parts.
struct StepTree {
  std::size_t products = 0;   ///< distinct products (assemblies and parts) reached from the roots
  std::size_t instances = 0;  ///< product instances of the expanded tree (every placement of a product)
  std::vector<StepNode> roots;
};

/// Reads an assembly: a folder of part files (STL ASCII/binary, OBJ, PLY, OFF; one part per file,
/// named after its stem), one multi-object OBJ (one part per `o`/`g` group) or a STEP file (.step,
/// .stp: one part per solid instance, named by the path of instance and product names, with the B-rep
/// face of every triangle). Every part is checked
/// (see check.h) and repaired where that is safe; warnings land in Assembly::warnings.
/// Throws InputError naming the file and the problem; UsageError for an invalid unit.
Assembly read_assembly(const std::string& path, const ReadOptions& opt = {});
/// read_assembly, and for a STEP file its assembly tree into `tree` (left empty for other inputs).
Assembly read_assembly(const std::string& path, const ReadOptions& opt, StepTree* tree);

/// Reads one mesh file as a single part (all groups of an OBJ together). Unchecked.
Part read_mesh_file(const std::string& path);

/// Writes binary STL (float32), atomically. Throws InputError on I/O failure.
void write_stl(const std::string& path, const Vertices& V, const Faces& F, const std::string& header = "kinex");

/// One mesh input format as the registry lists it (mesh/src/formats.cpp: a new format is a reader in a
/// file of its own and one entry there). Exactly one of the two readers is set. Parts come back unchecked.
struct MeshFormat {
  std::string name;                     ///< "STL", "STEP"
  std::vector<std::string> extensions;  ///< lower case, with the dot; matched in any case
  /// A part file (one part per file in a folder): its objects, one for most formats, one per `o`/`g`
  /// group for OBJ, named where the file names them (else empty: the caller names them after the file).
  std::vector<Part> (*objects)(const std::string& path) = nullptr;
  /// A whole-assembly file (STEP): every part, in the file's own unit, and its tree (may be null).
  Assembly (*assembly)(const std::string& path, const ReadOptions& opt, StepTree* tree) = nullptr;
};

/// Every mesh format kinex reads, in the order messages list them.
const std::vector<MeshFormat>& mesh_formats();
/// The format of a file, by its extension (any case); null when none reads it.
const MeshFormat* mesh_format(const std::string& path);
/// The formats' extensions as messages list them (".stl, .obj, .ply or .off"): the part files' only, or
/// all; `last_joint` between the last two (" or ", ", ").
std::string mesh_extensions(bool part_files_only, const std::string& last_joint = " or ");

/// True for the extensions read_assembly takes as part files in a folder (.stl .obj .ply .off, any case).
bool is_mesh_file(const std::string& path);

/// True for the extensions read as whole assemblies (STEP: .step .stp, any case).
bool is_step_file(const std::string& path);

}  // namespace kx
