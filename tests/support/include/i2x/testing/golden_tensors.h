// Reads the exporter's golden tensors (models/*/golden/scene_*/): a JSON
// manifest [{name, dtype, shape, file}] of raw little-endian files. Tensors
// with N_max rows are stored with only the present agents' rows; they come
// back zero-padded to the element count the caller asks for.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace i2x::testing {

template <typename T>
std::vector<T> load_golden_tensor(const std::filesystem::path& dir, const std::string& manifest,
                                  const std::string& name, size_t elements, int* rows = nullptr) {
  const auto entries = nlohmann::json::parse(std::ifstream(dir / manifest));
  for (const auto& e : entries) {
    if (e["name"] != name) continue;
    const std::string want = sizeof(T) == 8 ? "int64" : "float32";
    if (e["dtype"].get<std::string>() != want) {
      throw std::runtime_error(name + ": dtype " + e["dtype"].get<std::string>() + ", want " +
                               want);
    }
    size_t n = 1;
    for (const auto& d : e["shape"]) n *= d.get<size_t>();
    if (n > elements) throw std::runtime_error(name + ": more elements than the model's");
    std::vector<T> v(elements, T{});
    std::ifstream in(dir / e["file"].get<std::string>(), std::ios::binary);
    in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
    if (!in)
      throw std::runtime_error((dir / e["file"].get<std::string>()).string() + ": short read");
    if (rows) *rows = e["shape"].empty() ? 1 : e["shape"][0].get<int>();
    return v;
  }
  throw std::runtime_error((dir / manifest).string() + ": no tensor " + name);
}

}  // namespace i2x::testing
