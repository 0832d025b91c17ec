#include "i2x/io/kernel_drops.h"

#include <cstring>

namespace i2x::io {

bool KernelDropCounter::enable(int fd) {
  const int on = 1;
  seen_ = 0;
  enabled_ = ::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) == 0;
  return enabled_;
}

uint32_t KernelDropCounter::take_new_drops(msghdr& msg) {
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SO_RXQ_OVFL) continue;
    uint32_t total = 0;
    std::memcpy(&total, CMSG_DATA(c), sizeof total);
    const uint32_t fresh = total - seen_;
    seen_ = total;
    return fresh;
  }
  return 0;
}

}  // namespace i2x::io
