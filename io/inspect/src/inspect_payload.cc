// `i2x-inspect payload`: a V2X payload capture (io/payload/capture.h) as JSON
// lines, one per datagram, with its verification status.
#include <ostream>
#include <string>

#include "i2x/io/inspect.h"
#include "i2x/payload/capture.h"

namespace i2x::io {

void add_payload_subcommand(CLI::App& app, InspectContext& context) {
  auto* sub = app.add_subcommand("payload", "Decode a capture of V2X prediction payload fragments");
  auto capture = std::make_shared<std::string>();
  sub->add_option("capture", *capture, "capture file (u32 little-endian length + datagram)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->callback([&context, capture] {
    payload::CaptureStats stats;
    std::string error;
    if (!payload::decode_capture_to_json_lines(*capture, *context.out, &stats, &error)) {
      *context.err << "i2x-inspect payload: " << error << "\n";
      context.status = 1;
      return;
    }
    *context.out << "{\"summary\":{\"records\":" << stats.records
                 << ",\"accepted\":" << stats.accepted << ",\"rejected\":" << stats.rejected
                 << ",\"truncated_tail\":" << (stats.truncated_tail ? "true" : "false") << "}}\n";
    context.status = 0;
  });
}

}  // namespace i2x::io
