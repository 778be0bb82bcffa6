// The one error chokepoint of the DDS adapters: every Cyclone DDS return code goes through
// check(), which throws DdsError naming the call and dds_strretcode's reason.
#pragma once

#include <dds/dds.h>

#include <stdexcept>
#include <string>

namespace l2f::dds {

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& operation, dds_return_t return_code);
  // The Cyclone return code (DDS_RETCODE_TIMEOUT, DDS_RETCODE_OUT_OF_RESOURCES, ...).
  dds_return_t return_code() const noexcept { return return_code_; }

 private:
  dds_return_t return_code_;
};

// Throws DdsError("dds_create_writer: Bad Parameter (-3)") when rc < 0; returns rc otherwise
// (entity handles and counts are non-negative return values).
dds_return_t check(dds_return_t rc, const char* operation);

}  // namespace l2f::dds
