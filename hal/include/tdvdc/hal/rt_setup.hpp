// Process set-up before the real-time loop starts (set-up side: may allocate and throw). Call it
// on the thread that will run the loop: the scheduling policy and the affinity are per thread,
// the memory settings per process. Steps, in order:
//   1. malloc tuning: mallopt(M_TRIM_THRESHOLD, -1), mallopt(M_MMAP_MAX, 0): freed memory is
//      never returned to the OS and nothing is mmap'ed, so the heap only ever grows;
//   2. mlockall(MCL_CURRENT | MCL_FUTURE): no page of the process can be paged out;
//   3. prefault the stack: touch prefault_stack_bytes below the current frame;
//   4. prefault the heap: malloc + touch + free prefault_heap_bytes (kept by step 1);
//   5. SCHED_FIFO at fifo_priority (pthread_setschedparam on the calling thread);
//   6. CPU affinity of the calling thread to `cpu`.
// enforce: the first failing step throws std::runtime_error naming the step, the value and the
// errno reason (the later steps are not attempted). Permissive: every step is attempted, failures
// are warnings in the report. Under the sanitizers steps 1-2 are theirs (no-ops or refused).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace tdvdc::hal {

struct RtSetupOptions {
  bool enforce = true;  // production default; CI and tests pass false
  bool lock_memory = true;
  std::size_t prefault_stack_bytes = 512 * 1024;       // 0: skip
  std::size_t prefault_heap_bytes = 64 * 1024 * 1024;  // 0: skip
  bool tune_malloc = true;
  int fifo_priority = 80;  // 1..99; 0: leave the scheduling policy alone
  int cpu = -1;            // -1: no affinity
};

struct RtSetupStep {
  std::string name;      // "malloc tuning", "mlockall", "stack prefault", "heap prefault", "SCHED_FIFO", "affinity"
  std::string what;      // the call and its value, e.g. "SCHED_FIFO priority 80"
  bool skipped = false;  // not requested by the options
  bool ok = false;
  int error_number = 0;  // errno of the failure (0 if none or not errno-based)
  std::string error;     // why it failed, with a hint; empty when ok
};

struct RtSetupReport {
  std::vector<RtSetupStep> steps;
  [[nodiscard]] bool allOk() const noexcept;  // no requested step failed
  [[nodiscard]] const RtSetupStep* find(const std::string& name) const noexcept;
};

RtSetupReport applyRtSetup(const RtSetupOptions& options);
// One line per step: "ok      SCHED_FIFO priority 80", "FAILED  ... : reason", "skipped ...".
std::string describe(const RtSetupReport& report);

}  // namespace tdvdc::hal
