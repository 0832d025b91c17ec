// run() of each foreign-export family member (codegen/tests/foreign), one
// cycle per iteration, on the exported inputs. bench/foreign_peers.py runs it
// beside ONNX Runtime on the same files.
#include <benchmark/benchmark.h>

#include <fstream>
#include <string>
#include <vector>

#include "family.h"

namespace {

std::vector<float> load(const std::string& path, std::size_t n) {
  std::vector<float> v(n);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(float)));
  return v;
}

void run_member(benchmark::State& state, const i2x::foreign::Member& m) {
  const std::string dir = std::string(I2X_FOREIGN_FAMILY) + "/" + m.name;
  const std::vector<float> x = load(dir + "/x.bin", m.x_elements);
  const std::vector<float> mask = load(dir + "/mask.bin", m.mask_elements);
  std::vector<float> y(m.y_elements);
  for (auto _ : state) {
    m.run(x.data(), mask.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
}

const bool registered = [] {
  for (const i2x::foreign::Member& m : i2x::foreign::family()) {
    benchmark::RegisterBenchmark((std::string("BM_Foreign/") + m.name).c_str(),
                                 [&m](benchmark::State& s) { run_member(s, m); })
        ->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
