// A mesh assembly as fit/ reads it: fit::Geometry answered by the contact engine (OBB trees and the
// contact kernels), and the extraction of a mesh assembly through it.
#pragma once

#include "kx/core/assembly.h"
#include "kx/fit/extract.h"
#include "kx/fit/geometry.h"
#include "kx/gpu/contacts.h"

#include <memory>

namespace kx::gpu {

/// A mesh assembly's geometry: OBB trees and the contact kernels. The assembly must outlive it.
std::unique_ptr<fit::Geometry> mesh_geometry(const Assembly& a, Backend backend);

/// The kinetic model of a mesh assembly: its geometry built on `backend`, then fit::extract (the trees'
/// time is the first of ExtractResult::phases). Throws InputError when a --base part does not exist.
fit::ExtractResult extract(const Assembly& a, const fit::ExtractOptions& opt = {}, Backend backend = Backend::Auto);

}  // namespace kx::gpu
