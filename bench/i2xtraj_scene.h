// A runner that owns a generated I2XTraj-RT of any size, one golden scene's
// inputs (i2x/testing/golden_scene.h) and its output buffers, and the peak
// stack of a call.
#pragma once

#include <pthread.h>
#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "i2x/testing/golden_scene.h"

namespace i2x::bench {

namespace fs = std::filesystem;

// The sparse case: scene_01 has 8 agents, so every size from 16 up holds all of them and every
// size runs the same scene (mostly padding rows at N = 256, whose work the integer GATv2 skips
// and the float one does not). On a board the source tree is not there:
// scripts/board-bench.sh ships the scene and names it in I2X_GOLDEN_SCENE.
inline fs::path default_scene() {
  if (const char* shipped = std::getenv("I2X_GOLDEN_SCENE")) return fs::path(shipped);
  return fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden/scene_01";
}

// The dense case: a busy junction with as many agents as the size holds (bench/dense_scene.py:
// 16, 64, 128 of 244 present, and all 244 at N = 256), made into the build tree by
// `cmake --build --preset P --target bench_dense_scenes` or named in I2X_DENSE_SCENES (the
// folder holding dense_<N>/). Empty when that size's scene is not there.
inline fs::path dense_scene(long long n_max) {
  const char* shipped = std::getenv("I2X_DENSE_SCENES");
#ifdef I2X_DENSE_SCENES_DIR
  const fs::path root = shipped ? fs::path(shipped) : fs::path(I2X_DENSE_SCENES_DIR);
#else
  if (!shipped) return {};
  const fs::path root(shipped);
#endif
  const fs::path dir = root / ("dense_" + std::to_string(n_max));
  return fs::exists(dir / "inputs.json") ? dir : fs::path();
}

// The model on one golden scene, its inputs and outputs bound once.
template <class Model>
struct Runner {
  golden::Scene scene;
  std::unique_ptr<Model> model = std::make_unique<Model>();
  // The model's scratch workspace (the runtime shares one among all sizes).
  std::unique_ptr<typename Model::Workspace> scratch =
      std::make_unique<typename Model::Workspace>();
  golden::Result result = golden::sized_result<Model>();
  typename Model::Inputs in = golden::cycle_inputs<Model>(scene);
  typename Model::Outputs out = golden::outputs<Model>(result);

  explicit Runner(const fs::path& dir = default_scene()) : scene(golden::read_scene<Model>(dir)) {
    init();
  }
  // The map's part of the graph (static inputs), which the runtime runs once per intersection.
  void init() { model->init(golden::map_inputs<Model>(scene), scratch->bytes); }
  void run() { model->run(in, out, scratch->bytes); }
};

// The deepest stack one call of fn() uses: fn runs on a thread whose stack
// is painted with a pattern, and the untouched part is counted afterwards.
template <class Fn>
size_t peak_stack_bytes(Fn fn) {
  constexpr size_t kStack = 1 << 20;
  constexpr unsigned char kPaint = 0xA5;
  void* stack = mmap(nullptr, kStack, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (stack == MAP_FAILED) throw std::runtime_error("mmap failed");
  std::memset(stack, kPaint, kStack);
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstack(&attr, stack, kStack);
  pthread_t thread;
  auto body = [](void* p) -> void* {
    (*static_cast<Fn*>(p))();
    return nullptr;
  };
  if (pthread_create(&thread, &attr, body, &fn) != 0) throw std::runtime_error("pthread_create");
  pthread_join(thread, nullptr);
  pthread_attr_destroy(&attr);
  // The stack grows down: the painted bytes left at the low end were never used.
  const auto* bytes = static_cast<const unsigned char*>(stack);
  size_t untouched = 0;
  while (untouched < kStack && bytes[untouched] == kPaint) ++untouched;
  munmap(stack, kStack);
  return kStack - untouched;
}

}  // namespace i2x::bench
