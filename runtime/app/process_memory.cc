#include "process_memory.h"

#include <cstdio>
#include <cstring>

namespace i2x::rsu_app {

ProcessMemory read_process_memory() {
  ProcessMemory m;
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return m;
  struct Field {
    const char* name;
    long* value;
  };
  const Field fields[] = {{"VmHWM:", &m.peak_rss_kb},
                          {"VmRSS:", &m.rss_kb},
                          {"RssAnon:", &m.anon_kb},
                          {"RssFile:", &m.file_kb}};
  char line[256];
  while (std::fgets(line, sizeof line, f)) {
    for (const Field& field : fields) {
      const size_t n = std::strlen(field.name);
      if (std::strncmp(line, field.name, n) == 0) std::sscanf(line + n, "%ld", field.value);
    }
  }
  std::fclose(f);
  return m;
}

}  // namespace i2x::rsu_app
