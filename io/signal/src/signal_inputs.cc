#include "i2x/io/signal_inputs.h"

namespace i2x::io {

PollResult CanSignalInput::poll(int64_t now_ns) {
  PollResult result;
  CanFrame frame;
  CanDecodeResult decoded;
  const DrainTimer timer(budget_);
  for (int i = 0; !timer.expired(i); ++i) {
    const ReadStatus status = source_.read(&frame);
    if (status == ReadStatus::kFailed) result.failed = true;
    if (status != ReadStatus::kFrame) return result;
    ++result.items;
    result.groups += feed_can_frame(frame, now_ns, codec_, tracker_, &decoded, &counters_);
  }
  result.over_budget = true;
  ++polls_over_budget_;
  return result;
}

bool SerialSignalInput::connect(const SerialPortConfig& config, std::string* error) {
  port_.reset();
  auto port = SerialPort::open(config, error);
  if (!port) return false;
  port_.emplace(std::move(*port));
  return true;
}

void SerialSignalInput::take(std::span<const uint8_t> payload, int64_t now_ns, PollResult* result) {
  ++result->items;
  const int n = decode_serial_payload(codec_, payload, now_ns, groups_, &framer_);
  for (int g = 0; g < n; ++g)
    result->groups += tracker_.update(groups_[static_cast<size_t>(g)]) ? 1 : 0;
}

void SerialSignalInput::disconnect(int64_t now_ns) {
  port_.reset();
  PollResult ignored;
  framer_.flush([&](uint8_t, std::span<const uint8_t> p) { take(p, now_ns, &ignored); });
}

PollResult SerialSignalInput::poll(int64_t now_ns) {
  PollResult result;
  if (!port_) return result;
  // A line at 115200 baud brings ~1.2 kB per cycle; 16 reads of 512 bytes is ample.
  for (int i = 0; i < 16; ++i) {
    const int n = port_->read(read_buffer_);
    if (n < 0) {
      result.failed = true;
      disconnect(now_ns);
      break;
    }
    if (n == 0) break;
    framer_.feed(std::span(read_buffer_).first(static_cast<size_t>(n)),
                 [&](uint8_t, std::span<const uint8_t> p) { take(p, now_ns, &result); });
  }
  return result;
}

PollResult TscbmSignalInput::poll(int64_t now_ns) {
  PollResult result;
  const DrainTimer timer(budget_);
  for (int i = 0; !timer.expired(i); ++i) {
    size_t n = 0;
    const UdpRead read = receiver_.read(datagram_, &n);
    if (read == UdpRead::kFailed) result.failed = true;
    if (read == UdpRead::kNone || read == UdpRead::kFailed) return result;
    if (read == UdpRead::kOversized) continue;  // counted by the socket
    ++result.items;
    // An empty datagram is a wrong_length message: counted, and the read goes on.
    const int groups = decoder_.decode(std::span(datagram_).first(n), now_ns, groups_);
    for (int g = 0; g < groups; ++g)
      result.groups += tracker_.update(groups_[static_cast<size_t>(g)]) ? 1 : 0;
  }
  result.over_budget = true;
  ++polls_over_budget_;
  return result;
}

}  // namespace i2x::io
