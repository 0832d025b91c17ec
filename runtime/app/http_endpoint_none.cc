// i2x-rsu --http in a build without cpp-httplib (a cross build without the
// target's libcpp-httplib-dev): the option fails with a clear error.
#include "http_endpoint.h"
#include "http_view.h"

namespace httplib {
class Server {};  // never made: this build has no server
}  // namespace httplib

namespace i2x::rsu_app {

HttpEndpoint::HttpEndpoint(HttpView* view) : view_(view) {}
HttpEndpoint::~HttpEndpoint() = default;

bool HttpEndpoint::start(const std::string&, uint16_t, std::string* error) {
  *error = "this i2x-rsu was built without cpp-httplib (libcpp-httplib-dev): no HTTP endpoint";
  return false;
}

void HttpEndpoint::route() {}

}  // namespace i2x::rsu_app
