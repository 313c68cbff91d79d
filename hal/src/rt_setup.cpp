#include "tdvdc/hal/rt_setup.hpp"

#include <alloca.h>
#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace tdvdc::hal {

namespace {

std::size_t pageSize() {
  const long p = sysconf(_SC_PAGESIZE);
  return p > 0 ? static_cast<std::size_t>(p) : 4096;
}

// Touches `bytes` of fresh stack. noinline + volatile writes: the compiler can neither elide the
// stores nor fold the frame into the caller's; the frame is released on return but its pages
// stay mapped (and locked after mlockall).
[[gnu::noinline]] void touchStack(std::size_t bytes) {
  auto* volatile p = static_cast<volatile unsigned char*>(alloca(bytes));
  const std::size_t page = pageSize();
  for (std::size_t i = 0; i < bytes; i += page) p[i] = 1;
  p[bytes - 1] = 1;
}

// Room left below the current frame on this thread's stack, or 0 if unknown.
std::size_t stackRoom() {
  pthread_attr_t attr;
  if (pthread_getattr_np(pthread_self(), &attr) != 0) return 0;
  void* base = nullptr;
  std::size_t size = 0;
  const int rc = pthread_attr_getstack(&attr, &base, &size);
  pthread_attr_destroy(&attr);
  if (rc != 0) return 0;
  volatile char here = 0;
  const auto top = reinterpret_cast<std::uintptr_t>(&here);
  const auto low = reinterpret_cast<std::uintptr_t>(base);
  return top > low ? static_cast<std::size_t>(top - low) : 0;
}

std::string errnoText(int e) { return std::strerror(e); }

class Steps {
 public:
  explicit Steps(bool enforce) : enforce_(enforce) {}

  void skip(const char* name, std::string what) {
    RtSetupStep s;
    s.name = name;
    s.what = std::move(what);
    s.skipped = true;
    s.ok = true;
    report_.steps.push_back(std::move(s));
  }
  void ok(const char* name, std::string what) {
    RtSetupStep s;
    s.name = name;
    s.what = std::move(what);
    s.ok = true;
    report_.steps.push_back(std::move(s));
  }
  void fail(const char* name, std::string what, int error_number, std::string why) {
    RtSetupStep s;
    s.name = name;
    s.what = std::move(what);
    s.error_number = error_number;
    s.error = std::move(why);
    if (enforce_) throw std::runtime_error("real-time set-up failed: " + s.what + ": " + s.error);
    report_.steps.push_back(std::move(s));
  }
  RtSetupReport take() { return std::move(report_); }

 private:
  bool enforce_;
  RtSetupReport report_;
};

void tuneMalloc(Steps& steps) {
  const char* what = "mallopt(M_TRIM_THRESHOLD, -1) and mallopt(M_MMAP_MAX, 0)";
  // mallopt returns 1 on success, 0 on error, and sets no errno.
  if (mallopt(M_TRIM_THRESHOLD, -1) != 1)
    return steps.fail("malloc tuning", what, 0, "mallopt(M_TRIM_THRESHOLD) refused (not glibc malloc?)");
  if (mallopt(M_MMAP_MAX, 0) != 1)
    return steps.fail("malloc tuning", what, 0, "mallopt(M_MMAP_MAX) refused (not glibc malloc?)");
  steps.ok("malloc tuning", what);
}

void lockMemory(Steps& steps) {
  const char* what = "mlockall(MCL_CURRENT | MCL_FUTURE)";
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    const int e = errno;
    std::string why = errnoText(e);
    if (e == EPERM || e == ENOMEM) why += " (run as root or grant CAP_IPC_LOCK / raise memlock in limits.conf)";
    return steps.fail("mlockall", what, e, why);
  }
  steps.ok("mlockall", what);
}

void prefaultStack(Steps& steps, std::size_t bytes) {
  const std::string what = "stack prefault " + std::to_string(bytes) + " bytes";
  const std::size_t room = stackRoom();
  constexpr std::size_t kMargin = 64 * 1024;  // for this function's callers' and callees' frames
  if (room != 0 && bytes + kMargin > room) {
    return steps.fail("stack prefault", what, ENOMEM,
                      "only " + std::to_string(room) + " bytes of stack left on this thread (need the size + 64 KiB)");
  }
  touchStack(bytes);
  steps.ok("stack prefault", what);
}

void prefaultHeap(Steps& steps, std::size_t bytes) {
  const std::string what = "heap prefault " + std::to_string(bytes) + " bytes";
  auto* p = static_cast<volatile unsigned char*>(std::malloc(bytes));
  if (p == nullptr) return steps.fail("heap prefault", what, ENOMEM, errnoText(ENOMEM));
  const std::size_t page = pageSize();
  for (std::size_t i = 0; i < bytes; i += page) p[i] = 1;
  std::free(const_cast<unsigned char*>(p));  // stays in the process: see the malloc tuning
  steps.ok("heap prefault", what);
}

void setFifo(Steps& steps, int priority) {
  const std::string what = "SCHED_FIFO priority " + std::to_string(priority);
  const int lo = sched_get_priority_min(SCHED_FIFO);
  const int hi = sched_get_priority_max(SCHED_FIFO);
  if (priority < lo || priority > hi) {
    return steps.fail(
        "SCHED_FIFO", what, EINVAL,
        "outside the allowed " + std::to_string(lo) + ".." + std::to_string(hi) + " (0 leaves the policy alone)");
  }
  sched_param sp{};
  sp.sched_priority = priority;
  const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);  // returns the error number
  if (e != 0) {
    std::string why = errnoText(e);
    if (e == EPERM) why += " (run as root or grant CAP_SYS_NICE / rtprio in limits.conf)";
    return steps.fail("SCHED_FIFO", what, e, why);
  }
  steps.ok("SCHED_FIFO", what);
}

void setAffinity(Steps& steps, int cpu) {
  const std::string what = "CPU affinity to cpu " + std::to_string(cpu);
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  const std::string hint =
      " (this machine has " + std::to_string(online) + " CPUs online: 0.." + std::to_string(online - 1) + ")";
  if (cpu < 0) return steps.fail("affinity", what, EINVAL, errnoText(EINVAL) + hint);
  // A dynamically sized set, so an index beyond CPU_SETSIZE still reaches the kernel's check.
  const auto ncpu = static_cast<std::size_t>(cpu) + 1;
  cpu_set_t* set = CPU_ALLOC(ncpu);
  if (set == nullptr) return steps.fail("affinity", what, ENOMEM, errnoText(ENOMEM));
  const std::size_t size = CPU_ALLOC_SIZE(ncpu);
  CPU_ZERO_S(size, set);
  CPU_SET_S(static_cast<std::size_t>(cpu), size, set);
  const int e = pthread_setaffinity_np(pthread_self(), size, set);
  CPU_FREE(set);
  if (e != 0) return steps.fail("affinity", what, e, errnoText(e) + hint);
  steps.ok("affinity", what);
}

}  // namespace

bool RtSetupReport::allOk() const noexcept {
  for (const RtSetupStep& s : steps) {
    if (!s.ok) return false;
  }
  return true;
}

const RtSetupStep* RtSetupReport::find(const std::string& name) const noexcept {
  for (const RtSetupStep& s : steps) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

RtSetupReport applyRtSetup(const RtSetupOptions& o) {
  Steps steps(o.enforce);
  // Malloc first: the heap prefault below relies on free() keeping the block.
  if (o.tune_malloc)
    tuneMalloc(steps);
  else
    steps.skip("malloc tuning", "mallopt");
  if (o.lock_memory)
    lockMemory(steps);
  else
    steps.skip("mlockall", "mlockall");
  if (o.prefault_stack_bytes > 0)
    prefaultStack(steps, o.prefault_stack_bytes);
  else
    steps.skip("stack prefault", "stack prefault 0 bytes");
  if (o.prefault_heap_bytes > 0)
    prefaultHeap(steps, o.prefault_heap_bytes);
  else
    steps.skip("heap prefault", "heap prefault 0 bytes");
  if (o.fifo_priority != 0)
    setFifo(steps, o.fifo_priority);
  else
    steps.skip("SCHED_FIFO", "scheduling policy unchanged");
  if (o.cpu != -1)
    setAffinity(steps, o.cpu);
  else
    steps.skip("affinity", "no CPU affinity");
  return steps.take();
}

std::string describe(const RtSetupReport& report) {
  std::ostringstream os;
  for (const RtSetupStep& s : report.steps) {
    if (s.skipped)
      os << "skipped " << s.what << '\n';
    else if (s.ok)
      os << "ok      " << s.what << '\n';
    else
      os << "FAILED  " << s.what << ": " << s.error << '\n';
  }
  return os.str();
}

}  // namespace tdvdc::hal
