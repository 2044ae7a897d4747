// OpenCL backend: candidate pairs are tested by the tri_contacts kernel. The context and program are
// built once per process; each part's mesh is uploaded once per engine and kept on the device.
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include "backend.h"
#include "kernels/program_source.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <thread>
#include <map>
#include <mutex>
#include <sstream>

#include <sys/resource.h>

namespace kx::gpu {
namespace {

std::string device_info(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  clGetDeviceInfo(d, what, 0, nullptr, &n);
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

// The process-wide OpenCL state: one device, one context, the program built once.
struct ClState {
  cl_device_id device = nullptr;
  cl_context context = nullptr;
  cl_program program = nullptr;
  std::string name;
  bool host_memory = false;  // a CPU device works on host memory: buffers wrap the arrays, no copies
  std::string error;  // why no device could be used, when that is so
};

// The address-space limit of this process (ulimit -v, or -d), in KiB; 0 when there is none.
unsigned long long address_space_limit_kib() {
  unsigned long long kib = 0;
  for (int which : {RLIMIT_AS, RLIMIT_DATA}) {
    rlimit r{};
    if (::getrlimit(which, &r) == 0 && r.rlim_cur != RLIM_INFINITY) {
      const unsigned long long k = static_cast<unsigned long long>(r.rlim_cur) / 1024;
      kib = kib == 0 ? k : std::min(kib, k);
    }
  }
  return kib;
}

ClState& state() {
  static ClState& s = *new ClState;  // never destroyed: a background start may still be running at exit
  static std::once_flag once;
  std::call_once(once, [] {
    // PoCL compiles kernels with LLVM, which ends the process (abort, "LLVM ERROR: out of memory") when an
    // allocation fails, at load time and at each kernel launch. Under an address-space limit that can happen
    // with any input, so the driver is not loaded there: auto then runs the CPU backend.
    if (const unsigned long long kib = address_space_limit_kib()) {
      s.error = "an address-space limit is set (ulimit -v/-d " + std::to_string(kib) +
                " KiB); the OpenCL driver is not started under one, since it aborts the process when it runs out of memory "
                "(raise the limit with ulimit -v unlimited, or use --backend cpu)";
      return;
    }
    cl_uint np = 0;
    if (clGetPlatformIDs(0, nullptr, &np) != CL_SUCCESS || np == 0) {
      s.error = "no OpenCL platform is installed (an ICD such as pocl-opencl-icd)";
      return;
    }
    std::vector<cl_platform_id> plats(np);
    clGetPlatformIDs(np, plats.data(), nullptr);
    cl_device_id best = nullptr;
    int best_rank = -1;
    std::size_t devices_seen = 0;
    for (auto p : plats) {
      cl_uint nd = 0;
      if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) continue;
      std::vector<cl_device_id> devs(nd);
      clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, nd, devs.data(), nullptr);
      for (auto d : devs) {
        ++devices_seen;
        cl_device_fp_config fp64 = 0;
        clGetDeviceInfo(d, CL_DEVICE_DOUBLE_FP_CONFIG, sizeof fp64, &fp64, nullptr);
        if (fp64 == 0) continue;  // the kernels compute in double
        cl_device_type type = 0;
        clGetDeviceInfo(d, CL_DEVICE_TYPE, sizeof type, &type, nullptr);
        const int rank = (type & CL_DEVICE_TYPE_GPU) ? 2 : 1;
        if (rank > best_rank) {
          best = d;
          best_rank = rank;
        }
      }
    }
    if (!best) {
      s.error = devices_seen == 0
                    ? "the OpenCL platform shows no device (PoCL shows none, silently, when it cannot create its "
                      "kernel cache folder: set POCL_CACHE_DIR to a writable folder; POCL_DEBUG=all says more)"
                    : "no OpenCL device supports double precision (cl_khr_fp64)";
      return;
    }
    cl_int err = CL_SUCCESS;
    s.context = clCreateContext(nullptr, 1, &best, nullptr, nullptr, &err);
    if (err != CL_SUCCESS) {
      s.error = "cannot create an OpenCL context (error " + std::to_string(err) + ")";
      return;
    }
    const char* src = kProgramSource;
    s.program = clCreateProgramWithSource(s.context, 1, &src, nullptr, &err);
    if (err == CL_SUCCESS) err = clBuildProgram(s.program, 1, &best, "", nullptr, nullptr);
    if (err != CL_SUCCESS) {
      std::string log;
      if (s.program) {
        size_t n = 0;
        clGetProgramBuildInfo(s.program, best, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
        log.resize(n);
        clGetProgramBuildInfo(s.program, best, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
      }
      s.error = "the OpenCL program does not build on " + device_info(best, CL_DEVICE_NAME) + " (error " +
                std::to_string(err) + "): " + log.substr(0, 2000);
      return;
    }
    s.device = best;
    cl_device_type type = 0;
    clGetDeviceInfo(best, CL_DEVICE_TYPE, sizeof type, &type, nullptr);
    s.host_memory = (type & CL_DEVICE_TYPE_CPU) != 0;
    s.name = "opencl (" + device_info(best, CL_DEVICE_NAME) + ")";
  });
  return s;
}

void check(cl_int err, const char* what) {
  if (err != CL_SUCCESS) throw RuntimeFailure(std::string("OpenCL: ") + what + " failed (error " + std::to_string(err) + ")");
}

struct Buf {
  cl_mem m = nullptr;
  Buf() = default;
  explicit Buf(cl_mem x) : m(x) {}
  Buf(Buf&& o) noexcept : m(o.m) { o.m = nullptr; }
  Buf& operator=(Buf&& o) noexcept {
    std::swap(m, o.m);
    return *this;
  }
  ~Buf() {
    if (m) clReleaseMemObject(m);
  }
};

class ClBackend final : public PairBackend {
 public:
  explicit ClBackend(ClState& s) : s_(s) {
    cl_int err = CL_SUCCESS;
    queue_ = clCreateCommandQueue(s.context, s.device, 0, &err);
    check(err, "clCreateCommandQueue");
    kernel_ = clCreateKernel(s.program, "tri_contacts", &err);
    check(err, "clCreateKernel");
    rt_ = Buf(clCreateBuffer(s.context, CL_MEM_READ_ONLY, 12 * sizeof(double), nullptr, &err));
    check(err, "clCreateBuffer");
  }
  ~ClBackend() override {
    if (queue_) clFinish(queue_);
    if (kernel_) clReleaseKernel(kernel_);
    if (queue_) clReleaseCommandQueue(queue_);
  }
  const std::string& name() const override { return s_.name; }

  void begin(const MeshView& A, const MeshView& B, const double* Rt, double tol, double cos_facing) override {
    ma_ = &mesh(A);
    mb_ = &mesh(B);
    na_ = A.nf;
    nb_ = B.nf;
    tol_ = tol;
    cos_ = cos_facing;
    cl_int err = CL_SUCCESS;
    fa_ = Buf(clCreateBuffer(s_.context, CL_MEM_READ_WRITE, std::max<size_t>(1, na_), nullptr, &err));
    check(err, "clCreateBuffer");
    fb_ = Buf(clCreateBuffer(s_.context, CL_MEM_READ_WRITE, std::max<size_t>(1, nb_), nullptr, &err));
    check(err, "clCreateBuffer");
    const cl_uchar zero = 0;
    check(clEnqueueFillBuffer(queue_, fa_.m, &zero, 1, 0, std::max<size_t>(1, na_), 0, nullptr, nullptr), "fill");
    check(clEnqueueFillBuffer(queue_, fb_.m, &zero, 1, 0, std::max<size_t>(1, nb_), 0, nullptr, nullptr), "fill");
    check(clEnqueueWriteBuffer(queue_, rt_.m, CL_TRUE, 0, 12 * sizeof(double), Rt, 0, nullptr, nullptr), "write");
  }

  void add(const std::uint32_t* pairs, std::size_t n) override {
    if (n == 0) return;
    // Two pair buffers in turn: the host fills one while the device works on the other.
    Slot& sl = slots_[next_];
    next_ ^= 1;
    if (sl.done) {
      clWaitForEvents(1, &sl.done);
      clReleaseEvent(sl.done);
      sl.done = nullptr;
    }
    const std::size_t bytes = n * 2 * sizeof(std::uint32_t);
    if (sl.capacity < bytes) {
      cl_int err = CL_SUCCESS;
      sl.buf = Buf(clCreateBuffer(s_.context, CL_MEM_READ_ONLY, bytes, nullptr, &err));
      check(err, "clCreateBuffer");
      sl.capacity = bytes;
    }
    check(clEnqueueWriteBuffer(queue_, sl.buf.m, CL_TRUE, 0, bytes, pairs, 0, nullptr, nullptr), "write pairs");
    const cl_uint nn = static_cast<cl_uint>(n);
    int k = 0;
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &ma_->V.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &ma_->F.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &mb_->V.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &mb_->F.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &sl.buf.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_uint), &nn);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &rt_.m);
    clSetKernelArg(kernel_, k++, sizeof(double), &tol_);
    clSetKernelArg(kernel_, k++, sizeof(double), &cos_);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &fa_.m);
    clSetKernelArg(kernel_, k++, sizeof(cl_mem), &fb_.m);
    const size_t local = 64;
    const size_t global = (n + local - 1) / local * local;
    check(clEnqueueNDRangeKernel(queue_, kernel_, 1, nullptr, &global, &local, 0, nullptr, &sl.done), "enqueue kernel");
    clFlush(queue_);
  }

  void finish(std::vector<std::uint8_t>& flags_a, std::vector<std::uint8_t>& flags_b) override {
    flags_a.assign(na_, 0);
    flags_b.assign(nb_, 0);
    if (na_) check(clEnqueueReadBuffer(queue_, fa_.m, CL_TRUE, 0, na_, flags_a.data(), 0, nullptr, nullptr), "read flags");
    if (nb_) check(clEnqueueReadBuffer(queue_, fb_.m, CL_TRUE, 0, nb_, flags_b.data(), 0, nullptr, nullptr), "read flags");
    for (auto& sl : slots_)
      if (sl.done) {
        clReleaseEvent(sl.done);
        sl.done = nullptr;
      }
    // On a CPU device a buffer costs a host copy where the arrays miss the driver's alignment, and
    // making one is a memcpy: keep none between part pairs. A GPU keeps every part it has seen.
    if (s_.host_memory) meshes_.clear();
  }

  std::size_t memory_bytes() const override { return device_bytes_; }

 private:
  struct DevMesh {
    Buf V, F;
  };
  struct Slot {
    Buf buf;
    std::size_t capacity = 0;
    cl_event done = nullptr;
  };

  DevMesh& mesh(const MeshView& m) {
    auto it = meshes_.find(m.id);
    if (it != meshes_.end()) return it->second;
    cl_int err = CL_SUCCESS;
    DevMesh d;
    // The arrays outlive the engine's buffers (the assembly outlives the engine), so a CPU device may
    // use them in place; a GPU gets a copy.
    const cl_mem_flags how = CL_MEM_READ_ONLY | (s_.host_memory ? CL_MEM_USE_HOST_PTR : CL_MEM_COPY_HOST_PTR);
    d.V = Buf(clCreateBuffer(s_.context, how, std::max<size_t>(1, m.nv) * 3 * sizeof(double), const_cast<double*>(m.V), &err));
    check(err, "upload vertices");
    d.F = Buf(clCreateBuffer(s_.context, how, std::max<size_t>(1, m.nf) * 3 * sizeof(std::int32_t), const_cast<std::int32_t*>(m.F), &err));
    check(err, "upload faces");
    if (!s_.host_memory) device_bytes_ += m.nv * 24 + m.nf * 12;
    return meshes_.emplace(m.id, std::move(d)).first->second;
  }

  ClState& s_;
  cl_command_queue queue_ = nullptr;
  cl_kernel kernel_ = nullptr;
  Buf rt_, fa_, fb_;
  std::map<int, DevMesh> meshes_;
  DevMesh* ma_ = nullptr;
  DevMesh* mb_ = nullptr;
  std::size_t na_ = 0, nb_ = 0, device_bytes_ = 0;
  double tol_ = 0, cos_ = 0;
  Slot slots_[2];
  int next_ = 0;
};

}  // namespace

std::thread start_opencl() {
  static std::atomic<bool> started{false};
  if (started.exchange(true)) return {};
  try {
    return std::thread([] {
      try {
        state();
      } catch (...) {
        // Out of memory while loading the driver: state() is tried again, and fails with its reason, when an
        // engine asks for the device.
      }
    });
  } catch (const std::system_error&) {
    return {};  // no thread to be had: the set-up runs when an engine first asks for the device
  }
}

std::unique_ptr<PairBackend> make_opencl_backend(std::string& why) {
  ClState& s = state();
  if (!s.device) {
    why = s.error;
    return nullptr;
  }
  return std::make_unique<ClBackend>(s);
}

}  // namespace kx::gpu
