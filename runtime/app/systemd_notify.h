// The service manager's notification protocol (sd_notify(3)): READY=1 once the
// service is set up, WATCHDOG=1 after every completed cycle, STOPPING=1 on the
// way out. The unit (boards/systemd/i2x-rsu.service) runs i2x-rsu with
// Type=notify and WatchdogSec, so a cycle loop that hangs is restarted.
// Written here rather than linked from libsystemd: it is one datagram to a unix
// socket, and the cross builds then need no target libsystemd. Outside systemd
// ($NOTIFY_SOCKET unset) every call does nothing.
#pragma once

#include <cstdint>
#include <string_view>

namespace i2x::rsu_app {

class SystemdNotifier {
 public:
  SystemdNotifier();  // reads $NOTIFY_SOCKET and $WATCHDOG_USEC; opens the socket
  ~SystemdNotifier();
  SystemdNotifier(const SystemdNotifier&) = delete;
  SystemdNotifier& operator=(const SystemdNotifier&) = delete;

  bool active() const { return fd_ >= 0; }
  // The watchdog's period the manager asked for, 0 when it asked for none.
  int64_t watchdog_usec() const { return watchdog_usec_; }

  void ready() { send("READY=1"); }
  void watchdog() { send("WATCHDOG=1"); }  // non-blocking, no allocation: runs in the cycle
  void stopping() { send("STOPPING=1"); }
  uint64_t failed_sends() const { return failed_; }

 private:
  void send(std::string_view message);

  int fd_ = -1;
  int64_t watchdog_usec_ = 0;
  uint64_t failed_ = 0;
};

}  // namespace i2x::rsu_app
