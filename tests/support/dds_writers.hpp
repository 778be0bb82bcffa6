// What tests of writer identities need on a real DDS domain: a writer's own GUID, and waiting
// until a reader has seen writers leave (Reader::wait_for_writers waits for writers to come).
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <thread>

#include "l2f/dds/entity.hpp"

namespace l2f::test {

// The GUID of `writer` as its 16 bytes (what Reader::WriterGuid::writer holds).
inline std::array<unsigned char, 16> guid_of(const dds::Writer& writer) {
  dds_guid_t guid{};
  if (dds_get_guid(writer.get(), &guid) != DDS_RETCODE_OK) ADD_FAILURE() << "dds_get_guid failed";
  std::array<unsigned char, 16> bytes{};
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = guid.v[i];
  return bytes;
}

// Blocks until `reader` matches at most `count` writers or `timeout` passes; returns whether it
// does. Polls: a status condition on SUBSCRIPTION_MATCHED would not fire on a reader whose
// ReaderListener consumes that status.
inline bool wait_until_matched_writers_at_most(const dds::Reader& reader, std::uint32_t count,
                                               std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (reader.matched_writers() > count && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return reader.matched_writers() <= count;
}

}  // namespace l2f::test
