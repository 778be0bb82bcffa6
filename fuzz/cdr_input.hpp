// Raw CDR bytes as a DDS reader receives them, decoded into the generated C sample the way
// Cyclone DDS 0.10 does on receipt (dds_stream_normalize_data checks and byte-swaps the bytes,
// dds_stream_read builds the sample), without a domain. The first input byte picks the
// encoding (bit 0: big-endian, bit 1: XCDR1 instead of XCDR2); the rest is the payload after
// the encapsulation header.
#pragma once

#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace l2f::fuzz {

template <typename Sample, typename OnSample>
void with_cdr_sample(const dds_topic_descriptor_t& descriptor, const std::uint8_t* data, std::size_t size,
                     OnSample&& on_sample) {
  if (size < 1 || size > (1u << 24)) return;
  const bool big_endian = data[0] & 1;
  const std::uint32_t xcdr = (data[0] & 2) ? 1 : 2;
  std::vector<char> bytes(data + 1, data + size);
  const auto length = static_cast<std::uint32_t>(bytes.size());
  std::uint32_t offset = 0;
  const bool swap = big_endian != (DDSRT_ENDIAN == DDSRT_BIG_ENDIAN);
  if (length == 0 || dds_stream_normalize_data(bytes.data(), &offset, length, swap, xcdr, descriptor.m_ops) == nullptr)
    return;
  void* sample = std::calloc(1, descriptor.m_size);
  dds_istream_t is;
  dds_istream_init(&is, length, bytes.data(), xcdr);
  dds_stream_read(&is, static_cast<char*>(sample), descriptor.m_ops);
  dds_istream_fini(&is);
  on_sample(*static_cast<const Sample*>(sample));
  dds_stream_free_sample(sample, descriptor.m_ops);
  std::free(sample);
}

}  // namespace l2f::fuzz
