// CPU reference backend: the same kx_pair_in_contact as the OpenCL kernel, over threads.
#include "kx/core/parallel.h"
#include "backend.h"
#include "kernels/trimath.h"

#include <algorithm>
#include <atomic>
#include <thread>

namespace kx::gpu {
namespace {

class CpuBackend final : public PairBackend {
 public:
  CpuBackend() : threads_(hardware_threads()) {}
  const std::string& name() const override { return name_; }

  void begin(const MeshView& A, const MeshView& B, const double* Rt, double tol, double cos_facing) override {
    A_ = A;
    B_ = B;
    std::copy(Rt, Rt + 12, Rt_);
    tol_ = tol;
    cos_facing_ = cos_facing;
    fa_.assign(A.nf, 0);
    fb_.assign(B.nf, 0);
  }

  void add(const std::uint32_t* pairs, std::size_t n) override {
    auto work = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) {
        const std::uint32_t a = pairs[2 * i], b = pairs[2 * i + 1];
        if (std::atomic_ref<std::uint8_t>(fa_[a]).load(std::memory_order_relaxed) &&
            std::atomic_ref<std::uint8_t>(fb_[b]).load(std::memory_order_relaxed))
          continue;  // both already known to be in contact
        if (kx_pair_in_contact(A_.V, A_.F, a, Rt_, B_.V, B_.F, b, tol_, cos_facing_)) {
          std::atomic_ref<std::uint8_t>(fa_[a]).store(1, std::memory_order_relaxed);
          std::atomic_ref<std::uint8_t>(fb_[b]).store(1, std::memory_order_relaxed);
        }
      }
    };
    const std::size_t t = n < 4096 ? 1 : threads_;
    if (t == 1) return work(0, n);
    parallel_ranges(n, work, t);
  }

  void finish(std::vector<std::uint8_t>& flags_a, std::vector<std::uint8_t>& flags_b) override {
    flags_a.swap(fa_);
    flags_b.swap(fb_);
  }

 private:
  std::string name_ = "cpu";
  std::size_t threads_;
  MeshView A_, B_;
  double Rt_[12] = {};
  double tol_ = 0, cos_facing_ = 0;
  std::vector<std::uint8_t> fa_, fb_;
};

}  // namespace

std::unique_ptr<PairBackend> make_cpu_backend() { return std::make_unique<CpuBackend>(); }

}  // namespace kx::gpu
