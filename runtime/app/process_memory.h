// The process's resident memory as the kernel counts it (/proc/self/status),
// for the run's summary and stats JSON and the soak's minute lines: numbers a
// reader can compare with `/usr/bin/time -v`'s "Maximum resident set size".
#pragma once

namespace i2x::rsu_app {

struct ProcessMemory {
  long peak_rss_kb = 0;  // VmHWM: the most resident at any time so far
  long rss_kb = 0;       // VmRSS: resident now
  long anon_kb = 0;      // RssAnon: heap, arenas, stacks
  long file_kb = 0;      // RssFile: the executable's and libraries' pages read
};

// Zeros when /proc/self/status cannot be read (not Linux). Start-up or
// end-of-run work: it opens a file.
ProcessMemory read_process_memory();

}  // namespace i2x::rsu_app
