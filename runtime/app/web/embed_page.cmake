# Writes OUT, a C++ file defining i2x::rsu_app::live_view_page() as the text
# of IN (the live view), so the page ships inside i2x-rsu: nothing to install
# beside it, nothing fetched at run time.
file(READ "${IN}" page)
string(FIND "${page}" ")i2x_page\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${IN} contains the raw string's delimiter")
endif()
file(WRITE "${OUT}" "// Generated from ${IN} by embed_page.cmake; do not edit.
#include <string_view>

namespace i2x::rsu_app {

std::string_view live_view_page() {
  static constexpr char kPage[] = R\"i2x_page(${page})i2x_page\";
  return {kPage, sizeof kPage - 1};
}

}  // namespace i2x::rsu_app
")
