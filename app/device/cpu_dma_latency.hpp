// Holds /dev/cpu_dma_latency at a target (PM QoS): while the file stays open with the value
// written, the CPUs avoid idle states whose exit latency exceeds it. cyclictest does this with 0
// by default, so our own wake-up latency is measured under the same condition (tdvdc-bench).
#pragma once

#include <cstdint>
#include <string>

namespace tdvdc::app {

class CpuDmaLatencyHold {
 public:
  explicit CpuDmaLatencyHold(std::int32_t latency_us = 0);  // never throws; see held()/error()
  ~CpuDmaLatencyHold();
  CpuDmaLatencyHold(const CpuDmaLatencyHold&) = delete;
  CpuDmaLatencyHold& operator=(const CpuDmaLatencyHold&) = delete;

  [[nodiscard]] bool held() const noexcept { return fd_ >= 0; }
  [[nodiscard]] const std::string& error() const noexcept { return error_; }  // why not held

 private:
  int fd_ = -1;
  std::string error_;
};

}  // namespace tdvdc::app
