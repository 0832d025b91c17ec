// The kernel's count of datagrams (or CAN frames) it dropped for a full
// receive buffer, as SO_RXQ_OVFL delivers it with each read: one counter for
// every socket io reads, so a flood that outruns us is counted, not silent.
#pragma once

#include <sys/socket.h>

#include <cstdint>

namespace i2x::io {

class KernelDropCounter {
 public:
  // Asks the kernel for its drop count on fd. Optional: a kernel (or an
  // emulator: qemu-user) without SO_RXQ_OVFL still delivers every datagram,
  // only the drops are then unknown (enabled() says so); false from here is
  // no reason to refuse the socket.
  bool enable(int fd);
  bool enabled() const { return enabled_; }

  // The drops since the previous read, from the SO_RXQ_OVFL message of one
  // recvmsg (0 when it carries none). The kernel's total is a running 32-bit
  // count since the socket opened: the difference survives its wrap.
  uint32_t take_new_drops(msghdr& msg);

  // Room for the drop count in a recvmsg control buffer.
  static constexpr size_t kControlBytes = CMSG_SPACE(sizeof(uint32_t));

 private:
  uint32_t seen_ = 0;  // the kernel's running total, as last read
  bool enabled_ = false;
};

}  // namespace i2x::io
