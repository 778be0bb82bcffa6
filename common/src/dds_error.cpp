#include "l2f/dds/error.hpp"

namespace l2f::dds {

DdsError::DdsError(const std::string& operation, dds_return_t return_code)
    : std::runtime_error(operation + ": " + dds_strretcode(return_code) + " (" + std::to_string(return_code) + ")"),
      return_code_(return_code) {}

dds_return_t check(dds_return_t rc, const char* operation) {
  if (rc < 0) throw DdsError(operation, rc);
  return rc;
}

}  // namespace l2f::dds
