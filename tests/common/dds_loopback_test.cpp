// DDS plumbing over the loopback configuration: a latest-value topic hands the newest sample to
// a reader that joins late, a back-pressure stream delivers every sample in order through a slow
// reader, and errors surface through check(). Publisher and subscriber run in separate
// processes (fork) so samples really cross the loopback interface. Each test has its own domain.
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <google/protobuf/util/message_differencer.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "../support/dds_writers.hpp"
#include "l2f/dds/config.hpp"
#include "l2f/dds/entity.hpp"
#include "l2f/dds/sample.hpp"
#include "l2f/idl/policy.hpp"
#include "l2f/idl/topics.hpp"
#include "l2f/idl/transitions.hpp"

namespace l2f::dds {
namespace {

using namespace std::chrono_literals;

// One-way byte channel between parent and child (poll() waits, no sleeping).
class Pipe {
 public:
  Pipe() {
    if (::pipe(fds_) != 0) std::abort();
  }
  ~Pipe() {
    ::close(fds_[0]);
    ::close(fds_[1]);
  }
  void signal() const {
    const char byte = 1;
    if (::write(fds_[1], &byte, 1) != 1) std::abort();
  }
  bool wait(std::chrono::milliseconds timeout) const {
    pollfd descriptor{fds_[0], POLLIN, 0};
    if (::poll(&descriptor, 1, static_cast<int>(timeout.count())) != 1) return false;
    char byte = 0;
    return ::read(fds_[0], &byte, 1) == 1;
  }

 private:
  int fds_[2];
};

// Runs body() in a child process that exits with its return value (1 on an exception); an
// alarm ends a child that hangs.
template <typename Body>
pid_t spawn(Body&& body) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  ::alarm(60);
  int code = 1;
  try {
    code = body();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "child: %s\n", error.what());
  }
  std::fflush(nullptr);
  ::_exit(code);
}

// The child's exit status (-1 if it did not exit normally).
int wait_for_exit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

policy::PolicySnapshot actor_snapshot(std::uint64_t version) {
  policy::PolicySnapshot s;
  s.set_run_id("loopback-test");
  s.set_policy_version(version);
  s.set_training_step(1000 * version);
  const int sizes[] = {146, 64, 64, 4};
  for (int l = 0; l < 3; ++l) {
    auto* layer = s.add_layers();
    layer->set_input_size(sizes[l]);
    layer->set_output_size(sizes[l + 1]);
    layer->set_activation(policy::TANH);
    for (int i = 0; i < sizes[l] * sizes[l + 1]; ++i) layer->add_weights(0.001f * static_cast<float>(i % 997) - 0.5f);
    for (int i = 0; i < sizes[l + 1]; ++i) layer->add_biases(static_cast<float>(version) + 0.01f * static_cast<float>(i));
  }
  s.set_observation_size(146);
  return s;
}

TEST(DdsConfig, UnsetUriBecomesTheProjectsLoopbackFile) {
  const char* before = std::getenv("CYCLONEDDS_URI");
  const std::string saved = before == nullptr ? "" : before;
  ::unsetenv("CYCLONEDDS_URI");
  const std::string uri = ensure_cyclonedds_uri();
  EXPECT_EQ(uri, loopback_config_uri());
  ASSERT_EQ(uri.rfind("file://", 0), 0u) << uri;
  EXPECT_TRUE(std::filesystem::is_regular_file(uri.substr(7))) << uri;
  EXPECT_EQ(uri.substr(uri.size() - 12), "loopback.xml") << uri;
  EXPECT_STREQ(std::getenv("CYCLONEDDS_URI"), uri.c_str());
  // A value set on purpose (e.g. multihost.xml) is left alone.
  ::setenv("CYCLONEDDS_URI", "file:///elsewhere.xml", 1);
  EXPECT_EQ(ensure_cyclonedds_uri(), "file:///elsewhere.xml");
  if (saved.empty())
    ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  else
    ::setenv("CYCLONEDDS_URI", saved.c_str(), 1);
}

TEST(DdsLoopback, LatestValueReachesAReaderThatJoinsLate) {
  constexpr dds_domainid_t kDomain = 101;
  constexpr std::uint64_t kLastVersion = 5;
  Pipe published, done;
  const pid_t child = spawn([&] {
    Participant participant(kDomain);
    const Topic topic = idl::policy_topic(participant);
    const Writer writer(participant, topic, idl::policy_qos());
    OwnedSample<l2f_msg_dds__PolicySnapshot_> sample(l2f_msg_dds__PolicySnapshot__desc);
    for (std::uint64_t version = 1; version <= kLastVersion; ++version) {
      idl::to_wire(actor_snapshot(version), *sample);
      writer.write(sample.get());
    }
    published.signal();
    // The writer serves late joiners from its history: stay until the reader has its sample.
    return done.wait(30s) ? 0 : 2;
  });
  ASSERT_TRUE(published.wait(30s)) << "publisher did not report publishing";

  Participant participant(kDomain);
  const Topic topic = idl::policy_topic(participant);
  const Reader reader(participant, topic, idl::policy_qos());
  const ReadCondition data(reader);
  WaitSet waitset(participant);
  waitset.attach(data, 1);
  std::vector<policy::PolicySnapshot> received;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (received.empty() && std::chrono::steady_clock::now() < deadline) {
    waitset.wait(deadline - std::chrono::steady_clock::now());
    reader.take_each<l2f_msg_dds__PolicySnapshot_>([&](const l2f_msg_dds__PolicySnapshot_& wire, const dds_sample_info_t&) {
      policy::PolicySnapshot snapshot;
      const auto rejection = idl::from_wire(wire, snapshot);
      EXPECT_FALSE(rejection) << rejection->reason << ": " << rejection->detail;
      received.push_back(snapshot);
    });
  }
  done.signal();
  EXPECT_EQ(wait_for_exit(child), 0) << "publisher exit code";
  ASSERT_EQ(received.size(), 1u) << "samples delivered to the late joiner (KEEP_LAST 1)";
  EXPECT_EQ(received[0].policy_version(), kLastVersion) << "the late joiner must get the newest version";
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equivalent(received[0], actor_snapshot(kLastVersion)))
      << "snapshot changed on the wire";
}

TEST(DdsLoopback, BackPressureStreamDeliversEverySampleInOrderToASlowReader) {
  constexpr dds_domainid_t kDomain = 102;
  constexpr std::uint64_t kBatches = 400;
  constexpr std::size_t kStepsPerBatch = 16;
  // Far fewer batches in flight than the stream carries, so the writer must wait for the reader.
  constexpr std::int32_t kInFlight = 16;
  const Qos qos = back_pressure_stream_qos(kInFlight, 5s);
  Pipe done;
  const pid_t child = spawn([&] {
    Participant participant(kDomain);
    const Topic topic = idl::transitions_topic(participant);
    const Writer writer(participant, topic, qos);
    if (!writer.wait_for_readers(1, 20s)) return 3;
    OwnedSample<l2f_wire_TransitionBatch> sample(l2f_wire_TransitionBatch_desc);
    std::vector<learner::StepRecord> steps(kStepsPerBatch);
    for (std::uint64_t sequence = 0; sequence < kBatches; ++sequence) {
      for (std::size_t i = 0; i < kStepsPerBatch; ++i) {
        steps[i].actor_id = 3;
        steps[i].episode_id = sequence;
        steps[i].step_in_episode = static_cast<std::uint32_t>(i);
        steps[i].actor_state[0] = static_cast<float>(sequence);
      }
      idl::to_wire(idl::TransitionBatchHeader{"bp", 3, sequence, 0, 0}, steps, *sample);
      writer.write(sample.get());
    }
    if (!writer.wait_for_acknowledgments(30s)) return 4;
    return done.wait(30s) ? 0 : 2;
  });

  Participant participant(kDomain);
  const Topic topic = idl::transitions_topic(participant);
  const Reader reader(participant, topic, qos);
  const ReadCondition data(reader);
  WaitSet waitset(participant);
  waitset.attach(data, 1);
  ASSERT_TRUE(waitset.wait(20s) > 0) << "no transitions arrived";
  // A slow learner: the stream must hold the writer back, not drop samples.
  std::this_thread::sleep_for(300ms);
  std::uint64_t expected = 0, out_of_order = 0, rejected = 0, steps_received = 0;
  std::size_t first_take = 0;
  idl::TransitionBatchHeader header;
  std::vector<learner::StepRecord> steps;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  bool first = true;
  while (expected < kBatches && std::chrono::steady_clock::now() < deadline) {
    const std::size_t taken = reader.take_each<l2f_wire_TransitionBatch>(
        [&](const l2f_wire_TransitionBatch& wire, const dds_sample_info_t&) {
          if (idl::from_wire(wire, header, steps)) {
            ++rejected;
            return;
          }
          if (header.batch_sequence_number != expected || steps.size() != kStepsPerBatch ||
              steps[0].actor_state[0] != static_cast<float>(expected))
            ++out_of_order;
          expected = header.batch_sequence_number + 1;
          steps_received += steps.size();
        });
    if (first) first_take = taken, first = false;
    if (taken == 0) waitset.wait(deadline - std::chrono::steady_clock::now());
  }
  done.signal();
  EXPECT_EQ(wait_for_exit(child), 0) << "publisher exit code";
  EXPECT_EQ(expected, kBatches) << "batches delivered in order before the deadline";
  EXPECT_EQ(steps_received, kBatches * kStepsPerBatch) << "steps received";
  EXPECT_EQ(out_of_order, 0u) << "batches out of order or altered";
  EXPECT_EQ(rejected, 0u) << "batches rejected by the converter";
  EXPECT_LE(first_take, static_cast<std::size_t>(kInFlight)) << "reader held more than its resource limit";
}

TEST(DdsEntities, ErrorsNameTheCallAndGuardConditionsWakeWaitsets) {
  constexpr dds_domainid_t kDomain = 103;
  Participant participant(kDomain);
  try {
    const Topic topic(participant, l2f_wire_Status_desc, "no spaces allowed", Qos{});
    ADD_FAILURE() << "a topic name with spaces was accepted";
  } catch (const DdsError& error) {
    EXPECT_NE(std::string(error.what()).find("dds_create_topic"), std::string::npos) << error.what();
    EXPECT_LT(error.return_code(), 0) << error.what();
  }
  const GuardCondition stop(participant);
  WaitSet waitset(participant);
  waitset.attach(stop, 7);
  EXPECT_EQ(waitset.wait(1ms), 0u) << "untriggered waitset woke up";
  std::thread trigger([&] { stop.trigger(); });
  dds_attach_t tokens[2] = {0, 0};
  EXPECT_EQ(waitset.wait(10s, tokens), 1u) << "guard condition did not wake the waitset";
  trigger.join();
  EXPECT_EQ(tokens[0], 7) << "token of the triggered condition";
  EXPECT_TRUE(stop.triggered());
  // Entities are move-only owners: the moved-from one is empty and deletes nothing.
  Participant moved = std::move(participant);
  EXPECT_FALSE(participant) << "moved-from owner still holds a handle";
  EXPECT_TRUE(moved);
}

// The flag an actor checks every step instead of taking from an empty reader: raised when it is
// made (samples may predate the listener), raised again by each arriving sample, lowered once
// per raise; and a sample arriving after lower() is not missed.
TEST(DdsEntities, ReaderListenersArrivalFlagRisesWithEachArrivingSample) {
  constexpr dds_domainid_t kDomain = 104;
  Participant participant(kDomain);
  const Topic topic = idl::policy_topic(participant);
  const Writer writer(participant, topic, idl::policy_qos());
  const Reader reader(participant, topic, idl::policy_qos());
  const ReadCondition data(reader);
  WaitSet waitset(participant);
  waitset.attach(data, 1);
  ReaderListener arrivals(reader, {.arrivals = true, .writer_guids = false});
  EXPECT_TRUE(arrivals.lower()) << "a new flag is raised";
  EXPECT_FALSE(arrivals.lower()) << "lowered, with nothing arrived";
  ASSERT_TRUE(writer.wait_for_readers(1, 10s)) << "the reader did not match";
  OwnedSample<l2f_msg_dds__PolicySnapshot_> sample(l2f_msg_dds__PolicySnapshot__desc);
  std::uint64_t taken_version = 0;
  for (std::uint64_t version = 1; version <= 3; ++version) {
    idl::to_wire(actor_snapshot(version), *sample);
    writer.write(sample.get());
    ASSERT_EQ(waitset.wait(10s), 1u) << "version " << version << " never arrived";
    // The listener runs on Cyclone's delivery thread, before or after the read condition wakes us.
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    bool raised = false;
    while (!(raised = arrivals.lower()) && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
    EXPECT_TRUE(raised) << "version " << version << " arrived without raising the flag";
    EXPECT_FALSE(arrivals.lower()) << "one arrival raised the flag twice (version " << version << ")";
    reader.take_each<l2f_msg_dds__PolicySnapshot_>([&](const l2f_msg_dds__PolicySnapshot_& wire, const dds_sample_info_t&) {
      taken_version = wire.policy_version;
    });
    EXPECT_EQ(taken_version, version) << "taken after the flag";
  }
}

// The listener's other use: each writer's GUIDs, recorded when it matches, still name its samples
// after it is gone (Reader::writer_guid then knows nothing), and only the newest
// `remembered_writers` writers are kept: a flood of short-lived writers cannot grow the record.
TEST(DdsEntities, ReaderListenerRemembersTheNewestWritersGuidsAfterTheyLeft) {
  constexpr dds_domainid_t kDomain = 192;
  const Participant subscriber(kDomain), publisher(kDomain);
  const Topic reader_topic = idl::policy_topic(subscriber), writer_topic = idl::policy_topic(publisher);
  const Reader reader(subscriber, reader_topic, idl::policy_qos());
  ReaderListener listener(reader, {.arrivals = false, .writer_guids = true, .remembered_writers = 2});
  const ReadCondition data(reader);
  WaitSet waitset(subscriber);
  waitset.attach(data, 1);
  OwnedSample<l2f_msg_dds__PolicySnapshot_> sample(l2f_msg_dds__PolicySnapshot__desc);
  std::vector<dds_instance_handle_t> handles;
  std::vector<std::array<unsigned char, 16>> guids;
  for (std::uint64_t version = 1; version <= 3; ++version) {
    std::optional<Writer> writer;
    writer.emplace(publisher, writer_topic, idl::policy_qos());
    guids.push_back(test::guid_of(*writer));
    ASSERT_TRUE(writer->wait_for_readers(1, 10s)) << "writer " << version << " did not match";
    idl::to_wire(actor_snapshot(version), *sample);
    writer->write(sample.get());
    ASSERT_EQ(waitset.wait(10s), 1u) << "version " << version << " never arrived";
    dds_instance_handle_t handle = 0;
    reader.take_each<l2f_msg_dds__PolicySnapshot_>(
        [&](const l2f_msg_dds__PolicySnapshot_&, const dds_sample_info_t& info) { handle = info.publication_handle; });
    ASSERT_NE(handle, 0u) << "version " << version << " not taken";
    handles.push_back(handle);
    writer.reset();
    ASSERT_TRUE(test::wait_until_matched_writers_at_most(reader, 0, 10s))
        << "writer " << version << " still matched after its deletion";
    EXPECT_FALSE(reader.writer_guid(handle)) << "the reader itself still knows writer " << version;
    const auto recorded = listener.writer_guid(handle);
    ASSERT_TRUE(recorded) << "writer " << version << " forgotten as soon as it left";
    EXPECT_EQ(recorded->writer, guids.back()) << "writer " << version << "'s recorded GUID";
  }
  EXPECT_FALSE(listener.writer_guid(handles[0])) << "the oldest of 3 writers is still remembered (at most 2)";
  for (std::size_t i = 1; i < 3; ++i) {
    const auto recorded = listener.writer_guid(handles[i]);
    ASSERT_TRUE(recorded) << "writer " << i + 1 << " of the newest 2 forgotten";
    EXPECT_EQ(recorded->writer, guids[i]) << "writer " << i + 1 << "'s recorded GUID";
  }
  EXPECT_TRUE(listener.writer_participant(handles[0]).empty()) << "a forgotten writer's participant";
  EXPECT_EQ(listener.writer_participant(handles[2]).size(), 32u) << "participant GUID as hex";
}

}  // namespace
}  // namespace l2f::dds
