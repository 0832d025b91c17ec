// Runs one member of the foreign-export family on raw inputs:
//   foreign_family_run NAME IN_DIR OUT_DIR
// reads IN_DIR/x.bin (and IN_DIR/mask.bin when the member takes a mask),
// writes OUT_DIR/y.bin (raw little-endian float32). compare_family.py checks
// it against ONNX Runtime.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "family.h"

namespace {

bool read(const std::string& path, std::vector<float>* v) {
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(v->data()),
          static_cast<std::streamsize>(v->size() * sizeof(float)));
  return in.good() && in.peek() == std::char_traits<char>::eof();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: foreign_family_run NAME IN_DIR OUT_DIR\n");
    return 2;
  }
  for (const i2x::foreign::Member& m : i2x::foreign::family()) {
    if (std::strcmp(m.name, argv[1]) != 0) continue;
    std::vector<float> x(m.x_elements), mask(m.mask_elements), y(m.y_elements);
    const std::string in = argv[2];
    if (!read(in + "/x.bin", &x) || (m.mask_elements > 0 && !read(in + "/mask.bin", &mask))) {
      std::fprintf(stderr,
                   "foreign_family_run: %s: inputs in %s are missing or of the wrong size\n",
                   m.name, in.c_str());
      return 1;
    }
    m.run(x.data(), mask.data(), y.data());
    std::ofstream out(std::string(argv[3]) + "/y.bin", std::ios::binary);
    out.write(reinterpret_cast<const char*>(y.data()),
              static_cast<std::streamsize>(y.size() * sizeof(float)));
    return out.good() ? 0 : 1;
  }
  std::fprintf(stderr, "foreign_family_run: no member '%s'\n", argv[1]);
  return 2;
}
