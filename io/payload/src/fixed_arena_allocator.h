// A FlatBuffers allocator over one buffer allocated at start-up, so a builder
// reused every cycle never touches the heap.
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstdint>
#include <vector>

namespace i2x::payload::detail {

class FixedArenaAllocator final : public flatbuffers::Allocator {
 public:
  explicit FixedArenaAllocator(size_t bytes) : arena_(bytes) {}

  uint8_t* allocate(size_t size) override {
    if (!in_use_ && size <= arena_.size()) {
      in_use_ = true;
      return arena_.data();
    }
    // Only reached when a size bound is wrong; the allocation-counting test
    // catches that, and the heap keeps the builder correct meanwhile.
    return new uint8_t[size];
  }

  void deallocate(uint8_t* p, size_t) override {
    if (p == arena_.data()) {
      in_use_ = false;
    } else {
      delete[] p;
    }
  }

 private:
  std::vector<uint8_t> arena_;
  bool in_use_ = false;
};

}  // namespace i2x::payload::detail
