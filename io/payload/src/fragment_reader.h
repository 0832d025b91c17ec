// Verification and decoding of one fragment, shared by the receiver and the
// capture decoder. Read a fragment only after check() accepted it.
#pragma once

#include <span>

#include "curve_coding.h"
#include "i2x/payload/prediction_receiver.h"
#include "prediction_generated.h"

namespace i2x::payload::detail {

// Everything about one fragment that does not depend on earlier fragments.
FragmentStatus check(std::span<const uint8_t> bytes, const ReceiverConfig& config,
                     const fb::Prediction** out);
void read_signal(const fb::Prediction& p, io::SignalSnapshot* out);

// One agent of a fragment, in either PathCoding.
struct AgentRef {
  const fb::Agent* table = nullptr;  // Modes; null for a Curve record
  curve::AgentRecord record;         // Curve
  uint32_t track_id = 0;
};

// Walks the agents of a fragment check() accepted, in their order.
class AgentCursor {
 public:
  explicit AgentCursor(const fb::Prediction& p);
  bool next(AgentRef* out);

 private:
  const fb::Prediction* p_;
  std::span<const uint8_t> records_;
  size_t pos_ = 0;
  uint32_t tables_ = 0, index_ = 0;
};

uint32_t agent_count(const fb::Prediction& p);
void read_agent(const AgentRef& a, const fb::Prediction& p, ReceivedAgent* out);

}  // namespace i2x::payload::detail
