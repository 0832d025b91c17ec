// What one /snapshot costs the endpoint's worker (i2x-rsu --http): the last
// cycle's agents, their short histories and K modes rendered to JSON, at 16,
// 64 and 256 agents. The live view and a second client each fetch it at the
// cycle rate, on cores the cycle shares on a small board.
#include <benchmark/benchmark.h>

#include <cmath>

#include "http_view.h"

namespace {

using i2x::rsu_app::ViewFrame;
using i2x::rsu_app::ViewLimits;

// A frame as a busy cycle leaves it: every agent with a full history and six
// curved 50-step modes, coordinates of a few hundred metres.
ViewFrame busy_frame(int agents) {
  ViewFrame f(ViewLimits{.agents = agents, .modes = 6, .future_steps = 50, .heads = 16});
  f.any = true;
  f.cycle = 4242;
  f.modes = 6;
  f.future_steps = 50;
  f.agents = agents;
  for (int a = 0; a < agents; ++a) {
    const float x0 = 3.7f * static_cast<float>(a % 17) - 30.0f;
    const float y0 = 2.9f * static_cast<float>(a / 17) - 20.0f;
    auto& v = f.agent[static_cast<size_t>(a)];
    v = {.id = static_cast<uint32_t>(a + 1),
         .type = 1,
         .x = x0,
         .y = y0,
         .heading = 0.3f,
         .speed = 8.1f,
         .history = i2x::rsu_app::kViewHistorySteps,
         .probability = {0.41f, 0.23f, 0.14f, 0.11f, 0.07f, 0.04f}};
    for (int h = 0; h < v.history; ++h) {
      f.history_row(a)[h] = {x0 - 0.81f * static_cast<float>(10 - h),
                             y0 - 0.11f * static_cast<float>(h)};
    }
    for (int k = 0; k < 6; ++k) {
      for (int t = 0; t < 50; ++t) {
        const float s = 0.1f * static_cast<float>(t + 1);
        f.mode_row(a, k)[t] = {x0 + 8.1f * s, y0 + 0.13f * static_cast<float>(k) * s * s};
      }
    }
  }
  return f;
}

void BM_RenderSnapshot(benchmark::State& state) {
  const ViewFrame f = busy_frame(static_cast<int>(state.range(0)));
  const i2x::rsu_app::ViewStatic site;
  size_t bytes = 0;
  for (auto _ : state) {
    const std::string json = i2x::rsu_app::render_snapshot(f, site);
    bytes = json.size();
    benchmark::DoNotOptimize(json.data());
  }
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_RenderSnapshot)->Arg(16)->Arg(64)->Arg(256)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
