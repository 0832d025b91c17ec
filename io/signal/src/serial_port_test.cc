#include "i2x/io/serial_port.h"

#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <array>
#include <vector>

#include "i2x/io/serial_protocol.h"

namespace i2x::io {
namespace {

// Real bytes through a kernel pty pair: the controller writes the master side,
// the RSU reads the slave side through SerialPort exactly as a /dev/ttyUSB0.
class SerialPortTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::array<char, 128> name{};
    ASSERT_EQ(openpty(&master_, &slave_, name.data(), nullptr, nullptr), 0);
    config.path = name.data();
    std::string error;
    auto p = SerialPort::open(config, &error);
    ASSERT_TRUE(p) << error;
    port.emplace(std::move(*p));
  }
  void TearDown() override {
    if (master_ >= 0) close(master_);
    close(slave_);
  }

  void controller_writes(const std::vector<uint8_t>& bytes) {
    ASSERT_EQ(write(master_, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
  }
  std::vector<uint8_t> frame(uint8_t sequence, std::vector<uint8_t> payload) {
    std::vector<uint8_t> out(static_cast<size_t>(kSerialMaxFrame));
    out.resize(static_cast<size_t>(encode_serial_frame(sequence, payload, out)));
    return out;
  }
  // What the 10 Hz cycle does: take what is there, never wait.
  void drain() {
    std::array<uint8_t, 64> buffer{};  // smaller than a frame: forces split reads
    for (int i = 0; i < 100; ++i) {
      port->wait_readable(20);
      const int n = port->read(buffer);
      ASSERT_GE(n, 0);
      if (n == 0) return;
      framer.feed(std::span(buffer).first(static_cast<size_t>(n)),
                  [&](uint8_t seq, std::span<const uint8_t>) { sequences.push_back(seq); });
    }
  }

  int master_ = -1;
  int slave_ = -1;
  SerialPortConfig config;
  std::optional<SerialPort> port;
  SerialFramer framer;
  std::vector<int> sequences;
};

TEST_F(SerialPortTest, RawBytesSurviveTheLineDiscipline) {
  // 0x0A, 0x0D, 0x11 (XON), 0x03 (^C) and 0x7F would be mangled by a cooked tty.
  const std::vector<uint8_t> payload{0x0A, 0x0D, 0x11, 0x13, 0x03, 0x7F, 0x04, 0x1A};
  std::vector<uint8_t> stream = frame(1, payload);
  const std::vector<uint8_t> noise{0x0A, 0x0D, 0xFF};
  stream.insert(stream.end(), noise.begin(), noise.end());
  const std::vector<uint8_t> big = frame(2, std::vector<uint8_t>(200, 0xA5));
  stream.insert(stream.end(), big.begin(), big.end());
  controller_writes(stream);
  drain();
  EXPECT_EQ(sequences, (std::vector<int>{1, 2}));
  EXPECT_EQ(framer.count(SerialError::kGarbage), 3u);
  EXPECT_EQ(framer.count(SerialError::kBadCrc), 0u);
}

TEST_F(SerialPortTest, AFrameCutByAReconnectCostsOnlyThatFrame) {
  std::vector<uint8_t> cut = frame(5, std::vector<uint8_t>(32, 0x42));
  cut.resize(17);
  controller_writes(cut);
  drain();
  EXPECT_TRUE(sequences.empty());
  // The RSU reopens the line (cable pulled and replugged); the partial frame is gone.
  std::string error;
  port.reset();
  framer.flush([&](uint8_t seq, std::span<const uint8_t>) { sequences.push_back(seq); });
  auto reopened = SerialPort::open(config, &error);
  ASSERT_TRUE(reopened) << error;
  port.emplace(std::move(*reopened));
  controller_writes(frame(6, {1, 2, 3}));
  drain();
  EXPECT_EQ(sequences, (std::vector<int>{6}));
  EXPECT_EQ(framer.count(SerialError::kTruncated), 1u);
}

TEST_F(SerialPortTest, NoDataIsNotAnErrorButAHangUpIs) {
  std::array<uint8_t, 16> buffer{};
  EXPECT_EQ(port->read(buffer), 0);
  EXPECT_FALSE(port->wait_readable(0));
  close(master_);
  master_ = -1;
  EXPECT_EQ(port->read(buffer), -1);
}

TEST(SerialPort, OpenFailsReadably) {
  std::string error;
  SerialPortConfig config;
  config.path = "/nonexistent/ttyS9";
  EXPECT_FALSE(SerialPort::open(config, &error));
  EXPECT_NE(error.find("/nonexistent/ttyS9"), std::string::npos);
  config.path = "/dev/null";
  EXPECT_FALSE(SerialPort::open(config, &error));
  EXPECT_NE(error.find("not a terminal"), std::string::npos);
  config.baud = 12345;
  EXPECT_FALSE(SerialPort::open(config, &error));
  EXPECT_NE(error.find("baud"), std::string::npos);
}

}  // namespace
}  // namespace i2x::io
