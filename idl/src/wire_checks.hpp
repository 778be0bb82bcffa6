// Checks shared by the converters (private to idl/src).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

#include "l2f/idl/rejection.hpp"

namespace l2f::idl::detail {

// The index of the first non-finite value, or `count` when all are finite.
inline std::size_t first_non_finite(const float* values, std::size_t count) {
  for (std::size_t i = 0; i < count; ++i)
    if (!std::isfinite(values[i])) return i;
  return count;
}

inline Rejection reject(std::string reason, std::string detail) { return Rejection{std::move(reason), std::move(detail)}; }

// A received sequence must have a buffer when it has a length (Cyclone's deserializer always
// gives one; a hand-made sample may not).
template <typename Sequence>
bool malformed(const Sequence& sequence) {
  return sequence._length > 0 && sequence._buffer == nullptr;
}

inline std::string string_or_empty(const char* text) { return text == nullptr ? std::string() : std::string(text); }

}  // namespace l2f::idl::detail
