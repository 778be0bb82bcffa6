// Exports a verified policy snapshot (common/proto/policy.proto) in a form a consumer without
// the l2f code can use: a self-contained C99 header for flight-controller firmware (weights as
// static const float arrays, a plain C forward pass, the observation layout as macros and the
// snapshot's test vector with a self-test), or the whole snapshot as JSON through Protobuf's own
// JSON printer. Pure: the caller reads and writes the files (write_export does both for the CLI).
#pragma once

#include <stdexcept>
#include <string>

#include "policy.pb.h"

namespace l2f::exporter {

// Bad input: an unknown format or prefix, an unwritable output.
class ExportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Format { kCHeader, kJson };

// "c-header" or "json"; throws ExportError naming the known formats otherwise.
Format parse_format(const std::string& name);
// The format names parse_format accepts, in order.
inline constexpr const char* kFormatNames[] = {"c-header", "json"};

struct CHeaderOptions {
  // Prefix of every C name: <prefix>_act, <prefix>_self_test, PREFIX_OBSERVATION_SIZE, ... so
  // that one program can include the headers of several policies. A C identifier.
  std::string prefix = "l2f_policy";
  // Named in the header's first comment (where it came from); not otherwise used.
  std::string source = "";
};

// The C99 header of a snapshot. Verifies it first (l2f::policy::SnapshotError); ExportError for
// a prefix that is not a C identifier.
std::string c_header(const policy::PolicySnapshot& snapshot, const CHeaderOptions& options = {});

// The whole snapshot as JSON (google::protobuf::util::MessageToJsonString, field names as in
// the .proto, every field printed), verified first.
std::string json(const policy::PolicySnapshot& snapshot);

// The CLI's work: loads and verifies `policy_path`, writes the export to `out_path` atomically.
// SnapshotError for a missing or bad snapshot, ExportError for the rest.
void write_export(const std::string& policy_path, Format format, const std::string& out_path,
                  const CHeaderOptions& options = {});

}  // namespace l2f::exporter
