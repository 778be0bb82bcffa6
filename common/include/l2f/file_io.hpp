// Whole-file I/O of the libraries. Writes that a killed process or a power loss cannot leave
// half done: the bytes go to PATH.tmp, are flushed to the disk (fsync), the temporary is
// renamed over PATH, and the directory entry is flushed too. A reader sees the old file or the
// new one, never a mix (the ROADMAP's faults work kills processes with SIGKILL mid-write).
#pragma once

#include <optional>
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

// The whole content of PATH (bytes as they are), or nullopt when it cannot be opened or read;
// errno then says why (ENOENT: no such file), for the caller's own error message.
std::optional<std::string> read_file(const std::string& path);

}  // namespace l2f
