// Whole-file writes that a killed process or a power loss cannot leave half done: the bytes go
// to PATH.tmp, are flushed to the disk (fsync), and the temporary is renamed over PATH, and the
// directory entry is flushed too. A reader sees the old file or the new one, never a mix
// (the ROADMAP's faults work kills processes with SIGKILL mid-write).
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace l2f {

struct AtomicWriteError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Throws AtomicWriteError naming the path and the system's reason; PATH is then unchanged.
// durable = false skips both fsyncs (safe against a killed process, not against power loss).
void write_file_atomically(const std::string& path, std::string_view bytes, bool durable = true);

}  // namespace l2f
