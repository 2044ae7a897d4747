// The model as a human-readable table (what `kinex extract` prints without -o).
#pragma once

#include "kx/model/model.h"

#include <string>

namespace kx {

/// The human-readable table: joint, type, parts, axis, radius, residual (and what was not decided).
std::string joint_table(const Model& m);

}  // namespace kx
