// i2xtraj_eval_runner: the generated I2XTraj-RT models (float and fixed point,
// every size the board profile generates) behind a pipe, so that
// `python3 -m i2xtraj evaluate --cpp` scores the very C++ the runtime runs
// (model/i2xtraj/cpp_models.py is the other end).
//
//   i2xtraj_eval_runner --describe   JSON: sizes, and per size each tensor's name, dtype, elements
//   i2xtraj_eval_runner              requests on stdin, replies on stdout, until EOF
//
// A request (host byte order): "I2XR", u32 numeric (0 float, 1 fixed), u32 N
// (a generated size), u64 payload bytes, then every input of the card in the
// --describe order, raw, exactly k_<name>_elements each. The runner calls
// init() with the static inputs, then run(). The reply: u32 status (0 ok),
// i64 saturated inputs (fixed point, init() and run(); 0 for float), i64 index
// errors of this request, then every output raw; or a status of 1 and u32 length + message.
// A request for a size or numeric path the runner lacks, or with a payload of
// the wrong size, gets that error reply; a bad magic or a short header (the
// stream is out of step) ends the runner with status 1.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "i2xtraj_rt_fixed_sizes.h"
#include "i2xtraj_rt_sizes.h"

namespace {

// Every graph input and output in the order of the card (and of StaticInputs,
// Inputs, Outputs): X(name, C++ type, "dtype").
#define I2X_STATIC_INPUTS(X)               \
  X(lane_attr, float, "float32")           \
  X(lane_nbr_index, std::int64_t, "int64") \
  X(lane_nbr_edge, float, "float32")       \
  X(lane_nbr_mask, float, "float32")       \
  X(light_dir, float, "float32")           \
  X(mode_bounds, float, "float32")
#define I2X_FRAME_INPUTS(X)                 \
  X(agent_feat, float, "float32")           \
  X(agent_mask, float, "float32")           \
  X(hist_edge, float, "float32")            \
  X(agent_nbr_index, std::int64_t, "int64") \
  X(agent_nbr_edge, float, "float32")       \
  X(agent_nbr_mask, float, "float32")       \
  X(lane_index, std::int64_t, "int64")      \
  X(lane_edge, float, "float32")            \
  X(lane_edge_mask, float, "float32")       \
  X(light_edge, float, "float32")           \
  X(light_time, float, "float32")           \
  X(light_mask, float, "float32")           \
  X(agent_pose, float, "float32")
#define I2X_OUTPUTS(X)             \
  X(traj_map, float, "float32")    \
  X(traj_local, float, "float32")  \
  X(agent_probs, float, "float32") \
  X(scene_probs, float, "float32") \
  X(mode_order, std::int64_t, "int64")

bool read_all(void* p, size_t bytes) { return std::fread(p, 1, bytes, stdin) == bytes; }
void write_all(const void* p, size_t bytes) { std::fwrite(p, 1, bytes, stdout); }

// One generated class: its buffers and a lazily made model + workspace (MBs each).
template <class M>
struct Slot {
  std::unique_ptr<M> model;
  std::unique_ptr<typename M::Workspace> scratch;
#define I2X_BUFFER(name, type, dtype) std::vector<type> name;
  I2X_STATIC_INPUTS(I2X_BUFFER)
  I2X_FRAME_INPUTS(I2X_BUFFER)
  I2X_OUTPUTS(I2X_BUFFER)
#undef I2X_BUFFER

  static size_t input_bytes() {
    size_t b = 0;
#define I2X_BYTES(name, type, dtype) b += M::k_##name##_elements * sizeof(type);
    I2X_STATIC_INPUTS(I2X_BYTES)
    I2X_FRAME_INPUTS(I2X_BYTES)
#undef I2X_BYTES
    return b;
  }

  static void describe(bool first) {
    std::printf("%s\"%lld\":[", first ? "" : ",", static_cast<long long>(M::kN_max));
    const char* sep = "";
#define I2X_DESCRIBE(name, type, dtype)                                                   \
  std::printf("%s{\"name\":\"" #name "\",\"dtype\":\"" dtype "\",\"elements\":%zu}", sep, \
              M::k_##name##_elements);                                                    \
  sep = ",";
    I2X_STATIC_INPUTS(I2X_DESCRIBE)
    I2X_FRAME_INPUTS(I2X_DESCRIBE)
    I2X_OUTPUTS(I2X_DESCRIBE)
#undef I2X_DESCRIBE
    std::printf("]");
  }

  // Reads the payload and runs init() + run(); false when the stream broke.
  bool serve() {
    if (!model) {
      model = std::make_unique<M>();
      scratch = std::make_unique<typename M::Workspace>();
#define I2X_RESIZE(name, type, dtype) name.resize(M::k_##name##_elements);
      I2X_STATIC_INPUTS(I2X_RESIZE)
      I2X_FRAME_INPUTS(I2X_RESIZE)
      I2X_OUTPUTS(I2X_RESIZE)
#undef I2X_RESIZE
    }
#define I2X_READ(name, type, dtype) \
  if (!read_all(name.data(), name.size() * sizeof(type))) return false;
    I2X_STATIC_INPUTS(I2X_READ)
    I2X_FRAME_INPUTS(I2X_READ)
#undef I2X_READ
    // Counted over init() and run(): the map's inputs are quantized at the boundary too.
    const std::int64_t errors_before = model->index_errors();
    std::int64_t saturated_before = 0;
    if constexpr (requires { model->saturated_inputs(); }) {
      saturated_before = model->saturated_inputs();
    }
#define I2X_FIELD(name, type, dtype) .name = name.data(),
    model->init({I2X_STATIC_INPUTS(I2X_FIELD)}, scratch->bytes);
    model->run({I2X_FRAME_INPUTS(I2X_FIELD)}, {I2X_OUTPUTS(I2X_FIELD)}, scratch->bytes);
#undef I2X_FIELD
    std::int64_t saturated = 0;
    if constexpr (requires { model->saturated_inputs(); }) {
      saturated = model->saturated_inputs() - saturated_before;
    }
    const std::int64_t errors = model->index_errors() - errors_before;
    const std::uint32_t ok = 0;
    write_all(&ok, sizeof ok);
    write_all(&saturated, sizeof saturated);
    write_all(&errors, sizeof errors);
#define I2X_WRITE(name, type, dtype) write_all(name.data(), name.size() * sizeof(type));
    I2X_OUTPUTS(I2X_WRITE)
#undef I2X_WRITE
    return true;
  }
};

// The sizes of one numeric path, dispatched by N.
template <class... M>
struct Family {
  std::tuple<Slot<M>...> slots;

  static void describe() {
    bool first = true;
    ((Slot<M>::describe(first), first = false), ...);
  }

  // -1: no such size; otherwise whether the stream is still good.
  int serve(std::int64_t n, std::uint64_t payload, std::string* error) {
    int result = -1;
    auto try_size = [&]<class One>() {
      if (One::kN_max == n) result = serve_one<One>(payload, error);
    };
    (try_size.template operator()<M>(), ...);
    return result;
  }

  template <class One>
  int serve_one(std::uint64_t payload, std::string* error) {
    if (payload != Slot<One>::input_bytes()) {
      *error = "payload of " + std::to_string(payload) +
               " bytes, N = " + std::to_string(One::kN_max) + " takes " +
               std::to_string(Slot<One>::input_bytes());
      return 2;
    }
    return std::get<Slot<One>>(slots).serve() ? 1 : 0;
  }
};

using Float = i2x::models::WithI2xTrajRtSizes<Family>;
using Fixed = i2x::models::WithI2xTrajRtFixedSizes<Family>;

void reply_error(const std::string& message) {
  const std::uint32_t status = 1;
  const auto length = static_cast<std::uint32_t>(message.size());
  write_all(&status, sizeof status);
  write_all(&length, sizeof length);
  write_all(message.data(), message.size());
  std::fflush(stdout);
}

// Skips a payload the runner will not run, so the next request is read in step.
bool skip(std::uint64_t bytes) {
  char buffer[65536];
  while (bytes > 0) {
    const size_t n = bytes < sizeof buffer ? static_cast<size_t>(bytes) : sizeof buffer;
    if (!read_all(buffer, n)) return false;
    bytes -= n;
  }
  return true;
}

int serve() {
  auto flt = std::make_unique<Float>();
  auto fixed = std::make_unique<Fixed>();
  for (;;) {
    char magic[4];
    std::uint32_t numeric = 0, n = 0;
    std::uint64_t payload = 0;
    if (std::fread(magic, 1, 4, stdin) != 4) return 0;  // EOF between requests: done
    if (std::memcmp(magic, "I2XR", 4) != 0 || !read_all(&numeric, 4) || !read_all(&n, 4) ||
        !read_all(&payload, 8)) {
      std::fprintf(stderr, "i2xtraj_eval_runner: malformed request header\n");
      return 1;
    }
    std::string error;
    int r = -1;
    if (numeric == 0) {
      r = flt->serve(n, payload, &error);
    } else if (numeric == 1) {
      r = fixed->serve(n, payload, &error);
    } else {
      error = "numeric " + std::to_string(numeric) + " is neither 0 (float) nor 1 (fixed)";
      r = 2;
    }
    if (r == -1) error = "no generated size N = " + std::to_string(n);
    if (r == -1 || r == 2) {
      if (!skip(payload)) return 1;
      reply_error(error);
      continue;
    }
    if (r == 0) {
      std::fprintf(stderr, "i2xtraj_eval_runner: request payload ended early\n");
      return 1;
    }
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::strcmp(argv[1], "--describe") == 0) {
    std::printf("{\"float\":{");
    Float::describe();
    std::printf("},\"fixed\":{");
    Fixed::describe();
    std::printf("}}\n");
    return 0;
  }
  if (argc != 1) {
    std::fprintf(stderr, "usage: %s [--describe]   (requests on stdin, see the source's header)\n",
                 argv[0]);
    return 2;
  }
  return serve();
}
