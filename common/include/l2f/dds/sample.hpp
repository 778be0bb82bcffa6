// Owner of one sample of an idlc-generated C type: the sequences and strings it points to are
// allocated with dds_alloc and freed (DDS_FREE_CONTENTS) by the destructor, so a publisher can
// fill the same sample batch after batch without leaking or reallocating.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <utility>

namespace l2f::dds {

template <typename T>
class OwnedSample {
 public:
  // descriptor: the generated <Type>_desc matching T.
  explicit OwnedSample(const dds_topic_descriptor_t& descriptor) : descriptor_(&descriptor) {
    std::memset(&value_, 0, sizeof(T));
  }
  ~OwnedSample() { free_contents(); }
  OwnedSample(const OwnedSample&) = delete;
  OwnedSample& operator=(const OwnedSample&) = delete;
  OwnedSample(OwnedSample&& other) noexcept : descriptor_(other.descriptor_), value_(other.value_) {
    std::memset(&other.value_, 0, sizeof(T));
  }
  OwnedSample& operator=(OwnedSample&& other) noexcept {
    if (this != &other) {
      free_contents();
      descriptor_ = other.descriptor_;
      value_ = other.value_;
      std::memset(&other.value_, 0, sizeof(T));
    }
    return *this;
  }

  T& operator*() noexcept { return value_; }
  const T& operator*() const noexcept { return value_; }
  T* operator->() noexcept { return &value_; }
  const T* operator->() const noexcept { return &value_; }
  T* get() noexcept { return &value_; }
  const T* get() const noexcept { return &value_; }

 private:
  void free_contents() noexcept {
    dds_sample_free(&value_, descriptor_, DDS_FREE_CONTENTS);
    std::memset(&value_, 0, sizeof(T));
  }

  const dds_topic_descriptor_t* descriptor_;
  T value_;
};

// Sets a generated sequence's length, growing its dds_alloc'ed buffer when needed (new elements
// are zeroed, as dds_sample_free frees every element up to the buffer's maximum). Shrinking keeps
// the buffer and the contents of the elements past the new length, for reuse. Returns the buffer.
template <typename Sequence>
auto resize_sequence(Sequence& sequence, std::uint32_t length) {
  using Element = std::remove_pointer_t<decltype(sequence._buffer)>;
  if (length > sequence._maximum) {
    auto* grown = static_cast<Element*>(dds_realloc(sequence._buffer, std::size_t{length} * sizeof(Element)));
    std::memset(static_cast<void*>(grown + sequence._maximum), 0,
                std::size_t{length - sequence._maximum} * sizeof(Element));
    sequence._buffer = grown;
    sequence._maximum = length;
    sequence._release = true;
  }
  sequence._length = length;
  return sequence._buffer;
}

// Replaces a generated string field (char*, dds_alloc'ed) with a copy of `value`.
inline void assign_string(char*& field, const std::string& value) {
  dds_string_free(field);
  field = dds_string_dup(value.c_str());
}

}  // namespace l2f::dds
