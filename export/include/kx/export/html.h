// A self-contained HTML page of a kinetic model: the parts coloured by link, the joint axes, a slider per
// joint degree of freedom, the joint table. three.js (Debian's libjs-three) is inlined: no network at view time.
#pragma once

#include "kx/export/tree.h"
#include "kx/model/model.h"

#include <string>

namespace kx {

/// Writes `path`: one HTML file holding three.js and its OrbitControls (inlined from the libjs-three the
/// build found), the tree's meshes (per part, base64 float32 triangles in the link frame, metres), the
/// links as a nested scene graph, and a slider per degree of freedom within its limits (a free turn
/// -pi..pi; a planar slide the model's bounding-box diagonal) moving the child's subtree about or along the
/// axis, as URDF, MJCF and SDF do. Axes are drawn at their joints (needs_check joints in red), parts of the
/// model's `unresolved` contacts in magenta, and the joint table beside the view. No meshes folder.
///
/// The page publishes its state for checks: `document.body.dataset.kinex` is "ready" once built,
/// `data-meshes` and `data-sliders` count them, `data-unresolved-meshes` the magenta parts and
/// `data-check-rows` the red (needs_check) rows of the table, `data-webgl` says whether it could draw, `#kinex-errors`
/// lists any script error, and with `#selftest` in the URL `#kinex-selftest` holds, for each slider moved
/// alone to 70% of its range, the child link's world transform before and after (JSON, column-major).
ExportResult write_html(const RobotTree& t, const Model& m, const std::string& path);

}  // namespace kx
