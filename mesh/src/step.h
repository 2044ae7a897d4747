// STEP assemblies (AP203, AP214, AP242) through OpenCASCADE. OpenCASCADE's headers stay in step.cpp.
#pragma once

#include "kx/mesh/io.h"

#include <cstddef>
#include <string>
#include <vector>

namespace kx::detail {

/// Limits that keep a hostile file from running away (CLI.md: bad input is refused, never waited on).
inline constexpr std::size_t kMaxStepBytes = std::size_t{512} << 20;  ///< file size
inline constexpr std::size_t kMaxStepEntities = 20'000'000;           ///< entities of the parsed file
inline constexpr std::size_t kMaxStepSolids = 5000;                   ///< solid instances (parts)
inline constexpr std::size_t kMaxStepTriangles = 40'000'000;          ///< triangles of all parts together
inline constexpr double kMaxStepSeconds = 300;                        ///< transfer and tessellation together

/// Reads a STEP file as an assembly: one part per solid instance of the XCAF assembly tree, placed in the
/// file's frame, in the file's own length unit, tessellated by BRepMesh at a chordal deviation of a
/// quarter of the tolerance (opt.tolerance, else 2e-4 times the B-rep's bounding-box diagonal), with the
/// B-rep face of every triangle and each face's exact surface (Part::face_of_triangle, brep_faces).
/// OpenCASCADE runs in a child process (the program kx_step_reader, which loads the module libkx_step.so:
/// step.cpp).
/// Parts are unchecked (read_assembly checks them). `tree` (may be null) receives the assembly tree, its
/// solids indexing the parts. Throws InputError naming the file and the problem.
Assembly read_step(const std::string& path, const ReadOptions& opt, StepTree* tree = nullptr);

/// The child's entry in the module: reads `path`, tessellating on `threads` threads (0: every core the
/// process may use), and writes the answer to `fd` (see step.cpp). 0 when written.
using StepChildFn = int (*)(int fd, const char* path, const char* units, double tolerance, unsigned threads);
/// read_step with the child running `fn` instead of the module's entry (null: the module's; the fuzz target
/// links step.cpp and passes kx_step_child_read).
Assembly read_step_with(const std::string& path, const ReadOptions& opt, StepChildFn fn, StepTree* tree = nullptr);

/// The file-safe part name for a path of product and instance names (untrusted text).
std::string step_part_name(const std::vector<std::string>& path);

}  // namespace kx::detail

extern "C" int kx_step_child_read(int fd, const char* path, const char* units, double tolerance, unsigned threads);
