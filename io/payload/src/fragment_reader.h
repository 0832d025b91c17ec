// Verification and decoding of one fragment, shared by the receiver and the
// capture decoder. Read a fragment only after check() accepted it.
#pragma once

#include <span>

#include "i2x/payload/prediction_receiver.h"
#include "prediction_generated.h"

namespace i2x::payload::detail {

// Everything about one fragment that does not depend on earlier fragments.
FragmentStatus check(std::span<const uint8_t> bytes, const ReceiverConfig& config,
                     const fb::Prediction** out);
void read_signal(const fb::Prediction& p, io::SignalSnapshot* out);
void read_agent(const fb::Agent& a, const fb::Prediction& p, ReceivedAgent* out);

}  // namespace i2x::payload::detail
