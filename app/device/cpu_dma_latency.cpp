#include "cpu_dma_latency.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace tdvdc::app {

CpuDmaLatencyHold::CpuDmaLatencyHold(std::int32_t latency_us) {
  fd_ = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  if (fd_ < 0) {
    error_ = std::string("open /dev/cpu_dma_latency: ") + std::strerror(errno);
    return;
  }
  // The kernel reads a binary s32 (or a hex string); the request lasts while the fd is open.
  if (write(fd_, &latency_us, sizeof latency_us) != static_cast<ssize_t>(sizeof latency_us)) {
    error_ = std::string("write /dev/cpu_dma_latency: ") + std::strerror(errno);
    close(fd_);
    fd_ = -1;
  }
}

CpuDmaLatencyHold::~CpuDmaLatencyHold() {
  if (fd_ >= 0) close(fd_);
}

}  // namespace tdvdc::app
