// Raw CDR bytes decoded into the generated C sample exactly as a Cyclone DDS 0.10 reader does on
// receipt: the topic's own sertype builds a serdata from the bytes (ddsi_serdata_from_ser_iov:
// encapsulation header check, dds_stream_normalize, key extraction; what it refuses no reader
// ever sees), and the reader's take converts it (ddsi_serdata_to_sample). The sertype is the
// one dds_create_topic made for the descriptor, taken from a sample written and taken once in a
// participant of domain kFuzzDomainId on the project's loopback configuration (l2f::dds sets it):
// nothing is sent to another process.
//
// Input: the first byte picks the encoding (bit 0: big-endian, bit 1: XCDR1 instead of XCDR2;
// bits 2-3: the padding count of the encapsulation options), the rest is the payload after the
// 4-byte encapsulation header.
#pragma once

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <dds/ddsi/ddsi_serdata_default.h>
#include <dds/ddsi/ddsi_sertype.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "l2f/dds/entity.hpp"

namespace l2f::fuzz {

// Domain of the fuzz targets' participants (tests use 100-213).
constexpr dds_domainid_t kFuzzDomainId = 220;

class CdrReceiver {
 public:
  explicit CdrReceiver(const dds_topic_descriptor_t& descriptor)
      : participant_(kFuzzDomainId),
        topic_(dds_create_topic(participant_.get(), &descriptor, "l2f/fuzz", nullptr, nullptr)) {
    if (topic_ < 0) die("dds_create_topic", topic_);
    const dds_entity_t writer = dds_create_writer(participant_.get(), topic_, nullptr, nullptr);
    const dds_entity_t reader = dds_create_reader(participant_.get(), topic_, nullptr, nullptr);
    if (writer < 0 || reader < 0) die("dds_create_writer/reader", writer < 0 ? writer : reader);
    void* zero = std::calloc(1, descriptor.m_size);
    if (const dds_return_t rc = dds_write(writer, zero); rc < 0) die("dds_write", rc);
    std::free(zero);
    ddsi_serdata* taken = nullptr;
    dds_sample_info_t info;
    if (dds_takecdr(reader, &taken, 1, &info, DDS_ANY_STATE) != 1) die("dds_takecdr", 0);
    type_ = ddsi_sertype_ref(taken->type);
    ddsi_serdata_unref(taken);
    dds_delete(writer);
    dds_delete(reader);
  }
  ~CdrReceiver() { ddsi_sertype_unref(const_cast<ddsi_sertype*>(type_)); }

  // Calls on_sample with the sample a reader would take, or not at all if Cyclone refuses the
  // bytes.
  template <typename Sample, typename OnSample>
  void receive(const std::uint8_t* data, std::size_t size, OnSample&& on_sample) const {
    if (size < 1 || size > (1u << 24)) return;
    const std::uint32_t xcdr = (data[0] & 2) ? 1 : 2;
    const auto* defaults = reinterpret_cast<const ddsi_sertype_default*>(type_);
    const std::uint16_t native = ddsi_sertype_get_native_enc_identifier(xcdr, defaults->encoding_format);
    std::vector<unsigned char> bytes(4 + size - 1);
    std::memcpy(bytes.data(), &native, 2);
    // RTPS encapsulation ids: bit 0 of the second byte says little-endian (CDR_BE 00 00, CDR_LE 00 01).
    if (data[0] & 1) bytes[1] = static_cast<unsigned char>(bytes[1] & ~1u);
    bytes[2] = 0;
    bytes[3] = static_cast<unsigned char>((data[0] >> 2) & 3);
    std::memcpy(bytes.data() + 4, data + 1, size - 1);
    ddsrt_iovec_t iov;
    iov.iov_base = bytes.data();
    iov.iov_len = static_cast<ddsrt_iov_len_t>(bytes.size());
    ddsi_serdata* serdata = ddsi_serdata_from_ser_iov(type_, SDK_DATA, 1, &iov, bytes.size());
    if (serdata == nullptr) return;
    void* sample = ddsi_sertype_alloc_sample(type_);
    if (ddsi_serdata_to_sample(serdata, sample, nullptr, nullptr)) on_sample(*static_cast<const Sample*>(sample));
    ddsi_sertype_free_sample(type_, sample, DDS_FREE_ALL);
    ddsi_serdata_unref(serdata);
  }

 private:
  [[noreturn]] static void die(const char* what, dds_return_t rc) {
    std::fprintf(stderr, "fuzz harness: %s failed: %s\n", what, dds_strretcode(rc));
    std::abort();
  }
  l2f::dds::Participant participant_;
  dds_entity_t topic_;
  const ddsi_sertype* type_ = nullptr;
};

template <typename Sample, typename OnSample>
void with_cdr_sample(const dds_topic_descriptor_t& descriptor, const std::uint8_t* data, std::size_t size,
                     OnSample&& on_sample) {
  static const CdrReceiver receiver(descriptor);
  receiver.receive<Sample>(data, size, on_sample);
}

}  // namespace l2f::fuzz
