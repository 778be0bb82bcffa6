// Rejections of received samples (l2f/rejection.hpp, pure), under the wire converters' namespace.
#pragma once

#include "l2f/rejection.hpp"

namespace l2f::idl {
using l2f::Rejection;
using l2f::RejectionOr;
namespace reason = l2f::reason;
}  // namespace l2f::idl
