// The triangle-pair backend: evaluates candidate pairs the trees produced. One interface, two
// implementations (CPU, always built; OpenCL), both computing kx_pair_in_contact from trimath.h.
#pragma once

#include "kx/core/assembly.h"

#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace kx::gpu {

/// A part's mesh as the backends see it: flat arrays. id identifies the part for device caching.
struct MeshView {
  int id = -1;
  const double* V = nullptr;        ///< 3 per vertex
  const std::int32_t* F = nullptr;  ///< 3 per face
  std::size_t nv = 0, nf = 0;
};

class PairBackend {
 public:
  virtual ~PairBackend() = default;
  virtual const std::string& name() const = 0;
  /// Starts a part pair: flags for each side's triangles are cleared.
  /// Rt: A's placement, row-major 3x3 rotation then translation (12 doubles).
  virtual void begin(const MeshView& A, const MeshView& B, const double* Rt, double tol, double cos_facing) = 0;
  /// Tests candidate pairs (a0, b0, a1, b1, ...); may run asynchronously until finish().
  virtual void add(const std::uint32_t* pairs, std::size_t n) = 0;
  /// Waits for all batches and returns, per triangle of A and of B, 1 where it is in contact.
  virtual void finish(std::vector<std::uint8_t>& flags_a, std::vector<std::uint8_t>& flags_b) = 0;
  virtual std::size_t memory_bytes() const { return 0; }
};

std::unique_ptr<PairBackend> make_cpu_backend();
/// Starts finding the device and building the program on a new thread, which the caller joins
/// (make_opencl_backend waits for it too); an empty thread when the set-up was started before.
std::thread start_opencl();
/// Returns nullptr and sets why when no usable OpenCL device is there.
std::unique_ptr<PairBackend> make_opencl_backend(std::string& why);

}  // namespace kx::gpu
