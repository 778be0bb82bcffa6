// DdsTransitionSource (learner/src/dds_learner.cpp) on a real DDS domain: a batch is named by
// its writer's GUID (IncomingBatch::writer), also when the writer is gone before the learner
// takes the batch. An actor's last batch is often taken that way: the actor writes it, waits for
// the acknowledgement and exits, and Cyclone DDS then no longer knows the writer it came from.
// Named any other way, that batch would count as a second writer's claim on the actor's stream.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <optional>
#include <thread>
#include <vector>

#include "../support/dds_writers.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/idl/transitions.hpp"
#include "l2f/learner/dds_learner.hpp"

namespace l2f::learner {
namespace {

using namespace std::chrono_literals;
// This test's own DDS domain (every test has one, so ctest -j runs never meet).
constexpr int kDomain = 190;
constexpr std::uint32_t kStepsPerBatch = 16;

void write_batch(const dds::Writer& writer, std::uint64_t sequence) {
  dds::OwnedSample<l2f_wire_TransitionBatch> sample(l2f_wire_TransitionBatch_desc);
  std::vector<StepRecord> steps(kStepsPerBatch);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    steps[i].actor_id = 4;
    steps[i].episode_id = sequence;
    steps[i].step_in_episode = static_cast<std::uint32_t>(i);
  }
  idl::to_wire(idl::TransitionBatchHeader{"run-g", 4, sequence, 1, 0, 77}, steps, *sample);
  writer.write(sample.get());
}

// The next batch the source hands out within 20 s.
std::optional<IncomingBatch> next_batch(DdsTransitionSource& source) {
  std::vector<IncomingBatch> batches;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (source.take(batches, 1) > 0) return std::move(batches.front());
    source.wait(20ms);
  }
  return std::nullopt;
}

TEST(DdsTransitionSource, NamesABatchByItsWritersGuidAlsoWhenTheWriterIsGoneBeforeTheTake) {
  const dds::Participant learner(kDomain), actor(kDomain);
  DdsTransitionSource source(learner, kStepsPerBatch, 1024);
  const dds::Topic topic = idl::transitions_topic(actor);
  const auto qos = idl::transitions_qos(kStepsPerBatch, 1024);

  // A writer still there when its batch is taken.
  const dds::Writer present(actor, topic, qos);
  ASSERT_TRUE(present.wait_for_readers(1, 20s)) << "the learner's reader did not match";
  write_batch(present, 0);
  const auto first = next_batch(source);
  ASSERT_TRUE(first) << "no batch from the writer that stays";
  EXPECT_EQ(first->writer, DdsTransitionSource::identity_of_guid(test::guid_of(present)))
      << "IncomingBatch::writer of a batch whose writer is matched";

  // A writer that is gone, acknowledged, before its only batch is taken.
  std::array<unsigned char, 16> gone_guid{};
  {
    const dds::Writer gone(actor, topic, qos);
    ASSERT_TRUE(gone.wait_for_readers(1, 20s)) << "the learner's reader did not match the second writer";
    gone_guid = test::guid_of(gone);
    write_batch(gone, 1);
    ASSERT_TRUE(gone.wait_for_acknowledgments(20s)) << "the learner did not acknowledge the batch";
  }
  // Until the learner's reader has seen the writer go.
  (void)test::wait_until_matched_writers_at_most(source.reader(), 1, 20s);
  ASSERT_EQ(source.reader().matched_writers(), 1u) << "writers matched after the second one was deleted";
  const auto last = next_batch(source);
  ASSERT_TRUE(last) << "no batch from the writer that is gone";
  EXPECT_EQ(last->header.batch_sequence_number, 1u);
  EXPECT_EQ(last->writer, DdsTransitionSource::identity_of_guid(gone_guid))
      << "IncomingBatch::writer of a batch taken after its writer was deleted";
  EXPECT_NE(last->writer, first->writer) << "two writers, one name";
}

}  // namespace
}  // namespace l2f::learner
