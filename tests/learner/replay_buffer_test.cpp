// Compact replay buffer against a naive buffer that stores both full observations of every
// transition, built here the way an actor builds them (l2f::ActionHistory): episode ends,
// interleaved streams, lost actors, wrap-around, checkpoints, bad records and memory.
#include "l2f/learner/replay_buffer.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"
#include "l2f/rng.hpp"

namespace l2f::learner {
namespace {

using CriticKey = std::array<float, layout::kCriticObservationSize>;

// A transition with both observations in full: what a naive buffer stores.
struct NaiveTransition {
  std::vector<float> actor_observation, next_actor_observation;
  CriticKey critic_observation{}, next_critic_observation{};
  std::array<float, 4> action{};
  float reward = 0, terminated = 0, truncated = 0;
  std::uint64_t sequence = 0;     // index of the step among the accepted steps
  std::uint64_t oldest_needed = 0;  // sequence of step max(0, t - H) of its episode
};

// Feeds steps to the compact buffer and to a naive model of it, and knows which transitions
// the compact buffer must offer: those whose steps max(0, t - H) .. t + 1 are still among the
// last `capacity` accepted steps (the final step's next state is part of the step itself).
class NaiveReplay {
 public:
  NaiveReplay(std::size_t capacity, int history_length) : capacity_(capacity), H_(history_length) {}

  void accept(const StepRecord& step) {
    Stream& s = streams_[{step.actor_id, step.env_id}];
    if (step.step_in_episode == 0) {
      s.history = ActionHistory<float>(std::max(H_, 1));
      s.history.fill(step.initial_history_action);
      s.sequences.clear();
      s.pending.reset();
    }
    const std::uint64_t sequence = accepted_++;
    s.sequences.push_back(sequence);
    std::vector<float> observation(step.actor_state.begin(), step.actor_state.end());
    append_history(s, observation);
    if (s.pending) {
      s.pending->next_actor_observation = observation;
      s.pending->next_critic_observation = step.critic_observation;
      complete(*s.pending);
      s.pending.reset();
    }
    NaiveTransition t;
    t.actor_observation = observation;
    t.critic_observation = step.critic_observation;
    t.action = step.action;
    t.reward = step.reward;
    t.terminated = step.terminated ? 1.0f : 0.0f;
    t.truncated = step.truncated ? 1.0f : 0.0f;
    t.sequence = sequence;
    const std::size_t t_index = step.step_in_episode;
    t.oldest_needed = s.sequences[t_index >= static_cast<std::size_t>(H_) ? t_index - H_ : 0];
    s.history.push(step.action);
    if (step.terminated || step.truncated) {
      t.next_actor_observation.assign(step.next_actor_state.begin(), step.next_actor_state.end());
      append_history(s, t.next_actor_observation);
      t.next_critic_observation = step.next_critic_observation;
      complete(t);
    } else {
      s.pending = t;
    }
  }

  // Transitions the compact buffer must offer now, by critic observation.
  std::map<CriticKey, const NaiveTransition*> expected() const {
    std::map<CriticKey, const NaiveTransition*> out;
    const std::uint64_t window_begin = accepted_ > capacity_ ? accepted_ - capacity_ : 0;
    for (const auto& [key, t] : transitions_)
      if (t.oldest_needed >= window_begin) out.emplace(key, &t);
    return out;
  }
  const NaiveTransition* find(const CriticKey& key) const {
    auto it = transitions_.find(key);
    return it == transitions_.end() ? nullptr : &it->second;
  }

 private:
  struct Stream {
    ActionHistory<float> history;
    std::vector<std::uint64_t> sequences;  // of the current episode's steps
    std::optional<NaiveTransition> pending;
  };
  void complete(const NaiveTransition& t) { transitions_[t.critic_observation] = t; }
  // ActionHistory needs a length of at least 1; with H = 0 the observation has no history.
  void append_history(const Stream& s, std::vector<float>& observation) const {
    if (H_ > 0) observation.insert(observation.end(), s.history.window(), s.history.window() + 4 * H_);
  }

  std::size_t capacity_;
  int H_;
  std::uint64_t accepted_ = 0;
  std::map<std::pair<std::uint32_t, std::uint32_t>, Stream> streams_;
  std::map<CriticKey, NaiveTransition> transitions_;
};

// Episodes from several (actor, env) streams, interleaved at random. Episode ends: terminated,
// truncated, or cut short (the stream starts its next episode without a final step); a lost
// actor's streams stop for good in the middle of an episode.
class StepSource {
 public:
  struct Options {
    int actors = 1, envs = 1;
    std::uint32_t max_episode_length = 80;
    double cut_short_probability = 0.1;
    int lost_actor = -1;          // this actor goes silent ...
    std::uint64_t lost_after = 0;  // ... after this many steps overall
    // 0: every step from a random stream. Otherwise actors take turns, each sending this many
    // steps with its environments in round-robin order (how actors batch their steps).
    int batch_steps = 0;
  };
  StepSource(const Options& options, std::uint64_t seed) : options_(options), rng_(seed) {
    for (int a = 0; a < options.actors; ++a)
      for (int e = 0; e < options.envs; ++e) {
        Stream s;
        s.actor_id = static_cast<std::uint32_t>(a + 10);
        s.env_id = static_cast<std::uint32_t>(e);
        s.lost = false;
        s.episode_id = 100 * static_cast<std::uint64_t>(a);
        start_episode(s);
        streams_.push_back(s);
      }
  }

  StepRecord next() {
    ++emitted_;
    std::vector<std::size_t> live;
    for (std::size_t i = 0; i < streams_.size(); ++i) {
      if (options_.lost_actor >= 0 && emitted_ > options_.lost_after &&
          streams_[i].actor_id == static_cast<std::uint32_t>(options_.lost_actor + 10))
        streams_[i].lost = true;
      if (!streams_[i].lost) live.push_back(i);
    }
    Stream& s = streams_[pick(live)];
    StepRecord r;
    r.actor_id = s.actor_id;
    r.env_id = s.env_id;
    r.episode_id = s.episode_id;
    r.step_in_episode = s.step;
    for (auto& v : r.actor_state) v = static_cast<float>(rng_.uniform(-2, 2));
    for (auto& v : r.critic_observation) v = static_cast<float>(rng_.uniform(-2, 2));
    for (auto& v : r.action) v = static_cast<float>(rng_.uniform(-1, 1));
    r.reward = rng_.uniform01() < 0.5 ? 1.0f : 0.0f;
    r.initial_history_action = s.initial_history_action;
    const bool last = s.step + 1 == s.length;
    if (last && s.end == End::kTerminated) r.terminated = true;
    if (last && s.end == End::kTruncated) r.truncated = true;
    if (r.terminated || r.truncated) {
      for (auto& v : r.next_actor_state) v = static_cast<float>(rng_.uniform(-2, 2));
      for (auto& v : r.next_critic_observation) v = static_cast<float>(rng_.uniform(-2, 2));
    }
    if (last) {
      ++s.episode_id;
      start_episode(s);
    } else {
      ++s.step;
    }
    return r;
  }

 private:
  std::size_t pick(const std::vector<std::size_t>& live) {
    if (options_.batch_steps == 0) return live[rng_.uniform_index(live.size())];
    if (batch_left_ == 0) {
      batch_left_ = options_.batch_steps;
      ++turn_;
    }
    --batch_left_;
    // Live streams of the actor whose turn it is (the next live actor if it has none).
    for (int a = 0; a < options_.actors; ++a) {
      std::vector<std::size_t> mine;
      const auto actor = static_cast<std::uint32_t>((turn_ + a) % options_.actors + 10);
      for (std::size_t i : live)
        if (streams_[i].actor_id == actor) mine.push_back(i);
      if (!mine.empty()) return mine[(round_robin_++) % mine.size()];
    }
    return live.front();
  }

  enum class End { kTerminated, kTruncated, kCutShort };
  struct Stream {
    std::uint32_t actor_id = 0, env_id = 0;
    std::uint64_t episode_id = 0;
    std::uint32_t step = 0, length = 0;
    End end = End::kTerminated;
    float initial_history_action = 0;
    bool lost = false;
  };
  void start_episode(Stream& s) {
    s.step = 0;
    s.length = 1 + static_cast<std::uint32_t>(rng_.uniform_index(options_.max_episode_length));
    const double u = rng_.uniform01();
    s.end = u < options_.cut_short_probability ? End::kCutShort : (u < 0.55 ? End::kTerminated : End::kTruncated);
    // Mostly the sampler's history of zeros, sometimes another initial throttle (2u - 1).
    s.initial_history_action = rng_.uniform01() < 0.5 ? 0.0f : static_cast<float>(rng_.uniform(-1, 1));
  }

  Options options_;
  Rng rng_;
  std::vector<Stream> streams_;
  std::uint64_t emitted_ = 0;
  int batch_left_ = 0;
  std::uint64_t turn_ = 0, round_robin_ = 0;
};

CriticKey critic_key(const Batch& batch, Eigen::Index column) {
  CriticKey key;
  std::memcpy(key.data(), batch.critic_observation.col(column).data(), sizeof(key));
  return key;
}

// Every value of column `c` equals the naive transition, exactly.
::testing::AssertionResult column_matches(const Batch& batch, Eigen::Index c, const NaiveTransition& t) {
  auto compare = [&](const char* name, const float* got, const float* want, std::size_t n) -> std::string {
    for (std::size_t i = 0; i < n; ++i)
      if (!(got[i] == want[i]))
        return std::string(name) + "[" + std::to_string(i) + "] = " + std::to_string(got[i]) + ", naive " +
               std::to_string(want[i]) + " (step sequence " + std::to_string(t.sequence) + ")";
    return "";
  };
  const std::size_t rows = t.actor_observation.size();
  if (static_cast<std::size_t>(batch.actor_observation.rows()) != rows)
    return ::testing::AssertionFailure() << "actor observation rows " << batch.actor_observation.rows()
                                         << ", naive " << rows;
  for (const std::string& message :
       {compare("actor_observation", batch.actor_observation.col(c).data(), t.actor_observation.data(), rows),
        compare("next_actor_observation", batch.next_actor_observation.col(c).data(),
                t.next_actor_observation.data(), rows),
        compare("critic_observation", batch.critic_observation.col(c).data(), t.critic_observation.data(), 30),
        compare("next_critic_observation", batch.next_critic_observation.col(c).data(),
                t.next_critic_observation.data(), 30),
        compare("action", batch.action.col(c).data(), t.action.data(), 4),
        compare("reward", &batch.reward[c], &t.reward, 1), compare("terminated", &batch.terminated[c], &t.terminated, 1),
        compare("truncated", &batch.truncated[c], &t.truncated, 1)})
    if (!message.empty()) return ::testing::AssertionFailure() << message;
  return ::testing::AssertionSuccess();
}

// Gathers every sampleable transition and checks that the set is exactly the naive buffer's
// offer and that each one equals its naive transition.
void expect_equals_naive(const ReplayBuffer& buffer, const NaiveReplay& naive, const std::string& where) {
  const auto expected = naive.expected();
  ASSERT_EQ(buffer.sampleable(), expected.size()) << where << ": sampleable transitions, compact vs naive";
  if (expected.empty()) return;
  std::vector<std::size_t> positions(buffer.sampleable());
  std::iota(positions.begin(), positions.end(), std::size_t{0});
  Batch batch;
  buffer.gather(positions, batch);
  std::set<CriticKey> seen;
  for (Eigen::Index c = 0; c < batch.critic_observation.cols(); ++c) {
    const CriticKey key = critic_key(batch, c);
    auto it = expected.find(key);
    ASSERT_NE(it, expected.end()) << where << ": column " << c << " is not a transition the naive buffer offers"
                                  << (naive.find(key) ? " (it is an evicted or incomplete one)" : "");
    ASSERT_TRUE(seen.insert(key).second) << where << ": transition returned twice";
    ASSERT_TRUE(column_matches(batch, c, *it->second)) << where;
  }
}

struct Scenario {
  std::size_t capacity;
  int history_length;
  StepSource::Options source;
  std::uint64_t steps;
  std::uint64_t check_every;
};

void run_scenario(const Scenario& scenario, std::uint64_t seed) {
  ReplayBuffer buffer(scenario.capacity, scenario.history_length);
  NaiveReplay naive(scenario.capacity, scenario.history_length);
  StepSource source(scenario.source, seed);
  for (std::uint64_t i = 0; i < scenario.steps; ++i) {
    const StepRecord step = source.next();
    ASSERT_TRUE(buffer.add(step)) << "step " << i << " rejected";
    naive.accept(step);
    if ((i + 1) % scenario.check_every == 0 || i + 1 == scenario.steps) {
      expect_equals_naive(buffer, naive, "after " + std::to_string(i + 1) + " steps");
      if (::testing::Test::HasFatalFailure()) return;
    }
  }
  EXPECT_EQ(buffer.size(), std::min<std::uint64_t>(scenario.steps, scenario.capacity));
  EXPECT_EQ(buffer.total_added(), scenario.steps);
  EXPECT_EQ(buffer.rejections().total(), 0u);
}

TEST(ReplayBuffer, OneStreamAcrossTerminatedAndTruncatedEpisodeEnds) {
  StepSource::Options source;
  source.cut_short_probability = 0;
  run_scenario({100000, 32, source, 3000, 97}, 1);
}

TEST(ReplayBuffer, InterleavedStreamsOfThreeActorsTimesTwoEnvironments) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 2;
  run_scenario({100000, 32, source, 6000, 211}, 2);
}

TEST(ReplayBuffer, LostActorsLastStepIsNeverSampled) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 2;
  source.max_episode_length = 300;
  source.cut_short_probability = 0;
  source.lost_actor = 1;
  source.lost_after = 500;
  run_scenario({100000, 32, source, 3000, 101}, 3);
}

TEST(ReplayBuffer, WrapAroundWithCapacityBelowTheData) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 2;
  run_scenario({500, 32, source, 6000, 37}, 4);
}

TEST(ReplayBuffer, OneStreamWrapsAroundTheEndOfTheStorage) {
  StepSource::Options source;
  source.max_episode_length = 300;
  run_scenario({700, 32, source, 3000, 29}, 9);
}

TEST(ReplayBuffer, ActorsSendingBatchesOfRoundRobinEnvironments) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 4;
  source.max_episode_length = 200;
  source.batch_steps = 16;
  source.lost_actor = 2;
  source.lost_after = 3000;
  run_scenario({1000, 32, source, 6000, 53}, 10);
}

TEST(ReplayBuffer, WrapAroundShortHistoryAndTinyCapacities) {
  StepSource::Options source;
  source.actors = 2;
  source.envs = 2;
  source.max_episode_length = 12;
  for (const auto& [capacity, history] : std::vector<std::pair<std::size_t, int>>{
           {64, 4}, {40, 0}, {7, 3}, {3, 32}, {1, 32}, {1, 0}}) {
    SCOPED_TRACE("capacity " + std::to_string(capacity) + ", history " + std::to_string(history));
    run_scenario({capacity, history, source, 1500, 1}, 5 + capacity);
    if (HasFatalFailure()) return;
  }
}

TEST(ReplayBuffer, CapacityOneKeepsOnlyFirstStepsThatEndTheirEpisode) {
  ReplayBuffer buffer(1, 32);
  StepRecord step;
  step.terminated = true;
  step.critic_observation[0] = 7;
  ASSERT_TRUE(buffer.add(step));
  EXPECT_EQ(buffer.sampleable(), 1u) << "a one-step episode needs no other step";
  step.episode_id = 1;
  step.terminated = false;
  ASSERT_TRUE(buffer.add(step));
  EXPECT_EQ(buffer.sampleable(), 0u) << "an open step without its successor is not sampleable";
}

TEST(ReplayBuffer, SampleIsUniformOverSampleableTransitions) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 2;
  const std::size_t capacity = 300;
  ReplayBuffer buffer(capacity, 32);
  NaiveReplay naive(capacity, 32);
  StepSource steps(source, 6);
  for (int i = 0; i < 1000; ++i) {
    const StepRecord step = steps.next();
    ASSERT_TRUE(buffer.add(step));
    naive.accept(step);
  }
  const auto expected = naive.expected();
  ASSERT_GT(expected.size(), 50u);
  Rng rng(42);
  Batch batch;
  std::map<CriticKey, int> counts;
  const int batches = 400, batch_size = 256;
  for (int b = 0; b < batches; ++b) {
    buffer.sample(batch_size, rng, batch);
    for (Eigen::Index c = 0; c < batch_size; ++c) {
      const CriticKey key = critic_key(batch, c);
      auto it = expected.find(key);
      ASSERT_NE(it, expected.end()) << "sampled a transition the naive buffer does not offer";
      ASSERT_TRUE(column_matches(batch, c, *it->second));
      ++counts[key];
    }
  }
  // Each transition's count is binomial(N, 1/n): within 5 standard deviations of N/n.
  const double n = static_cast<double>(expected.size());
  const double draws = static_cast<double>(batches) * batch_size;
  const double mean = draws / n, sd = std::sqrt(draws * (1 / n) * (1 - 1 / n));
  EXPECT_EQ(counts.size(), expected.size()) << "transitions never sampled";
  for (const auto& [key, count] : counts) EXPECT_NEAR(count, mean, 5 * sd) << "count of one transition";
}

// td3.recent_sample_fraction: the first columns come from the newest window_steps stored steps,
// uniform over the sampleable transitions there; the other columns stay uniform over all.
TEST(ReplayBuffer, RecentColumnsAreUniformOverTheNewestStepsAndTheRestOverAll) {
  StepSource::Options source;
  source.actors = 3;
  source.envs = 2;
  const std::size_t capacity = 300;
  const std::uint64_t accepted = 1000, window = 60;
  ReplayBuffer buffer(capacity, 32);
  NaiveReplay naive(capacity, 32);
  StepSource steps(source, 7);
  for (std::uint64_t i = 0; i < accepted; ++i) {
    const StepRecord step = steps.next();
    ASSERT_TRUE(buffer.add(step));
    naive.accept(step);
  }
  const auto expected = naive.expected();
  std::set<CriticKey> in_window;
  for (const auto& [key, t] : expected)
    if (t->sequence >= accepted - window) in_window.insert(key);
  ASSERT_GT(in_window.size(), 20u);
  ASSERT_LT(in_window.size(), expected.size() / 2);

  // recent.columns 0 (or a window of 0) draws exactly what sample() draws.
  Rng a(5), b(5), c(5);
  Batch plain, none, no_window;
  buffer.sample(256, a, plain);
  buffer.sample(256, ReplayBuffer::RecentDraw{0, window}, b, none);
  buffer.sample(256, ReplayBuffer::RecentDraw{100, 0}, c, no_window);
  EXPECT_EQ(plain.critic_observation, none.critic_observation);
  EXPECT_EQ(plain.critic_observation, no_window.critic_observation);

  Rng rng(43);
  Batch batch;
  const int batches = 400, batch_size = 256, recent_columns = 100;
  std::map<CriticKey, int> recent_counts;
  std::uint64_t rest_in_window = 0, rest_draws = 0;
  for (int k = 0; k < batches; ++k) {
    buffer.sample(batch_size, ReplayBuffer::RecentDraw{recent_columns, window}, rng, batch);
    for (Eigen::Index col = 0; col < batch_size; ++col) {
      const CriticKey key = critic_key(batch, col);
      auto it = expected.find(key);
      ASSERT_NE(it, expected.end()) << "column " << col << " is not a transition the naive buffer offers";
      ASSERT_TRUE(column_matches(batch, col, *it->second));
      if (col < recent_columns) {
        ASSERT_GE(it->second->sequence, accepted - window)
            << "recent column " << col << ": step sequence " << it->second->sequence << ", window begins at "
            << accepted - window;
        ++recent_counts[key];
      } else {
        ++rest_draws;
        rest_in_window += in_window.count(key);
      }
    }
  }
  // Recent columns: each window transition's count is binomial(N, 1/n).
  const double n = static_cast<double>(in_window.size());
  const double draws = static_cast<double>(batches) * recent_columns;
  const double mean = draws / n, sd = std::sqrt(draws * (1 / n) * (1 - 1 / n));
  EXPECT_EQ(recent_counts.size(), in_window.size()) << "window transitions never drawn by a recent column";
  for (const auto& [key, count] : recent_counts) EXPECT_NEAR(count, mean, 5 * sd) << "recent count of one transition";
  // The other columns: the window's share of them is its share of all sampleable transitions.
  const double p = n / static_cast<double>(expected.size());
  const double rest = static_cast<double>(rest_draws);
  EXPECT_NEAR(static_cast<double>(rest_in_window), rest * p, 5 * std::sqrt(rest * p * (1 - p)))
      << "uniform columns drawn from the window";
}

// A window without a sampleable transition (one stream's open episode: its last step has no next
// observation yet) leaves the recent columns to the uniform draw, so a batch still comes out.
TEST(ReplayBuffer, RecentColumnsFallBackToTheWholeBufferWhenTheWindowHasNothingSampleable) {
  ReplayBuffer buffer(100, 4);
  NaiveReplay naive(100, 4);
  StepSource::Options source;
  source.cut_short_probability = 0;
  StepSource steps(source, 3);
  StepRecord step;
  for (int i = 0; i < 200 || step.terminated || step.truncated; ++i) {
    step = steps.next();
    ASSERT_TRUE(buffer.add(step));
    naive.accept(step);
  }
  ASSERT_GT(buffer.sampleable(), 0u);
  const auto expected = naive.expected();
  Rng rng(9);
  Batch batch;
  buffer.sample(64, ReplayBuffer::RecentDraw{64, 1}, rng, batch);
  std::set<CriticKey> distinct;
  for (Eigen::Index col = 0; col < 64; ++col) {
    auto it = expected.find(critic_key(batch, col));
    ASSERT_NE(it, expected.end()) << "column " << col << " is not a transition the naive buffer offers";
    distinct.insert(it->first);
  }
  // Drawn over the whole buffer (~100 sampleable transitions), not piled on one.
  EXPECT_GE(distinct.size(), 20u) << "distinct transitions among 64 fallback columns";
}

TEST(ReplayBuffer, BatchIsSizedOnceAndSampleThrowsWhenEmpty) {
  ReplayBuffer buffer(100, 32);
  Rng rng(1);
  Batch batch;
  EXPECT_THROW(buffer.sample(4, rng, batch), std::logic_error);
  StepRecord step;
  ASSERT_TRUE(buffer.add(step));
  EXPECT_THROW(buffer.sample(4, rng, batch), std::logic_error) << "the step has no next observation yet";
  step.step_in_episode = 1;
  step.truncated = true;
  ASSERT_TRUE(buffer.add(step));
  EXPECT_EQ(buffer.sampleable(), 2u);
  buffer.sample(8, rng, batch);
  EXPECT_EQ(batch.actor_observation.rows(), 146);
  EXPECT_EQ(batch.actor_observation.cols(), 8);
  EXPECT_EQ(batch.next_critic_observation.rows(), 30);
  EXPECT_EQ(batch.terminated.cols(), 8);
  const float* observation = batch.actor_observation.data();
  const float* next_critic = batch.next_critic_observation.data();
  buffer.sample(8, rng, batch);
  EXPECT_EQ(batch.actor_observation.data(), observation) << "same batch shape must not reallocate";
  EXPECT_EQ(batch.next_critic_observation.data(), next_critic);
  const std::vector<std::size_t> outside{2};
  EXPECT_THROW(buffer.gather(outside, batch), std::out_of_range);
}

// A buffer's records, as save() hands them out.
std::vector<std::string> save_records(const ReplayBuffer& buffer) {
  std::vector<std::string> records;
  buffer.save([&](const std::string& record) { records.push_back(record); });
  return records;
}

void load_records(ReplayBuffer& buffer, const std::vector<std::string>& records) {
  std::size_t next = 0;
  buffer.load([&]() -> std::optional<std::string_view> {
    if (next == records.size()) return std::nullopt;
    return std::string_view(records[next++]);
  });
}

void expect_same_samples(const ReplayBuffer& a, const ReplayBuffer& b, std::uint64_t seed) {
  Rng rng_a(seed), rng_b(seed);
  Batch batch_a, batch_b;
  for (int i = 0; i < 20; ++i) {
    a.sample(256, rng_a, batch_a);
    b.sample(256, rng_b, batch_b);
    ASSERT_TRUE(batch_a.actor_observation == batch_b.actor_observation) << "batch " << i;
    ASSERT_TRUE(batch_a.next_actor_observation == batch_b.next_actor_observation) << "batch " << i;
    ASSERT_TRUE(batch_a.critic_observation == batch_b.critic_observation) << "batch " << i;
    ASSERT_TRUE(batch_a.next_critic_observation == batch_b.next_critic_observation) << "batch " << i;
    ASSERT_TRUE(batch_a.action == batch_b.action) << "batch " << i;
    ASSERT_TRUE(batch_a.reward == batch_b.reward) << "batch " << i;
    ASSERT_TRUE(batch_a.terminated == batch_b.terminated) << "batch " << i;
    ASSERT_TRUE(batch_a.truncated == batch_b.truncated) << "batch " << i;
  }
  EXPECT_EQ(rng_a.state().s, rng_b.state().s) << "both draw the same number of random values";
}

TEST(ReplayBuffer, SaveLoadRoundTripSamplesIdenticallyAndContinuesIdentically) {
  // 40,000 slots: three slot records.
  const std::size_t capacity = 40000;
  StepSource::Options options;
  options.actors = 3;
  options.envs = 2;
  options.lost_actor = 2;
  options.lost_after = 25000;
  StepSource source(options, 7);
  ReplayBuffer original(capacity, 32);
  for (int i = 0; i < 50000; ++i) original.add(source.next());
  StepRecord bad;
  bad.reward = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(original.add(bad));

  const std::vector<std::string> records = save_records(original);
  std::size_t largest = 0;
  for (const auto& record : records) largest = std::max(largest, record.size());
  EXPECT_LE(largest, std::size_t{5} << 20) << "largest record [bytes]: writing holds one record at a time";
  EXPECT_GE(records.size(), 6u) << "header, three slot records, sampleable, final states, streams, end";

  ReplayBuffer restored(capacity, 32);
  load_records(restored, records);
  EXPECT_EQ(restored.size(), original.size());
  EXPECT_EQ(restored.sampleable(), original.sampleable());
  EXPECT_EQ(restored.total_added(), original.total_added());
  EXPECT_EQ(restored.rejections().as_map(), original.rejections().as_map());
  EXPECT_EQ(restored.episodes_cut_short(), original.episodes_cut_short());
  expect_same_samples(original, restored, 11);

  for (int i = 0; i < 5000; ++i) {
    const StepRecord step = source.next();
    ASSERT_EQ(original.add(step), restored.add(step)) << "step " << i << " after the restore";
  }
  EXPECT_EQ(restored.sampleable(), original.sampleable());
  expect_same_samples(original, restored, 12);
  EXPECT_EQ(save_records(restored), save_records(original)) << "saved records after the same further steps";
}

// Records missing, repeated, swapped or cut, or from another buffer shape: a clear error, an
// empty buffer, and a good load afterwards still works. (A flipped byte inside a record is the
// checkpoint file's CRC to catch; the garbage test below shows the buffer survives it anyway.)
TEST(ReplayBuffer, MissingOrMisorderedRecordsThrowAndLeaveBufferEmpty) {
  StepSource::Options options;
  options.actors = 2;
  StepSource source(options, 8);
  ReplayBuffer original(40000, 32);
  for (int i = 0; i < 45000; ++i) original.add(source.next());
  const std::vector<std::string> records = save_records(original);
  ASSERT_GE(records.size(), 6u);

  ReplayBuffer restored(40000, 32);
  const auto expect_refused = [&](const std::vector<std::string>& bad, const std::string& what, const char* message) {
    load_records(restored, records);
    try {
      load_records(restored, bad);
      ADD_FAILURE() << what << " loaded";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << what << ": " << e.what();
    }
    EXPECT_EQ(restored.size(), 0u) << what << ": a failed load leaves the buffer empty";
    EXPECT_EQ(restored.sampleable(), 0u) << what;
  };
  for (std::size_t length : {std::size_t{0}, std::size_t{1}, std::size_t{2}, records.size() - 1}) {
    const std::vector<std::string> cut(records.begin(), records.begin() + static_cast<std::ptrdiff_t>(length));
    expect_refused(cut, "the first " + std::to_string(length) + " of " + std::to_string(records.size()) + " records",
                   "truncated");
  }
  for (std::size_t k = 1; k + 1 < records.size(); ++k) {
    auto dropped = records;
    dropped.erase(dropped.begin() + static_cast<std::ptrdiff_t>(k));
    expect_refused(dropped, "record " + std::to_string(k) + " dropped", "replay checkpoint");
    auto repeated = records;
    repeated.insert(repeated.begin() + static_cast<std::ptrdiff_t>(k), records[k]);
    expect_refused(repeated, "record " + std::to_string(k) + " repeated", "replay checkpoint corrupt");
  }
  auto swapped = records;
  std::swap(swapped[1], swapped[2]);
  expect_refused(swapped, "slot records swapped", "out of order");
  auto extra = records;
  extra.push_back(records.back());
  expect_refused(extra, "a record after the end", "after the end");
  auto unparsable = records;
  unparsable[1] = "\xff\xff\xff";
  expect_refused(unparsable, "a record that does not parse", "does not parse");

  ReplayBuffer other_capacity(30000, 32);
  try {
    load_records(other_capacity, records);
    ADD_FAILURE() << "a checkpoint of another capacity loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("capacity 40000"), std::string::npos) << e.what();
  }
  ReplayBuffer other_history(40000, 16);
  EXPECT_THROW(load_records(other_history, records), std::runtime_error);
  load_records(restored, records);
  expect_same_samples(original, restored, 13);
}

TEST(ReplayBuffer, LoadOfGarbageRecordsThrowsOrGivesAUsableBuffer) {
  StepSource::Options options;
  options.actors = 3;
  StepSource source(options, 14);
  ReplayBuffer original(300, 32);
  for (int i = 0; i < 1000; ++i) original.add(source.next());
  const std::vector<std::string> records = save_records(original);
  Rng rng(15);
  ReplayBuffer restored(300, 32);
  Batch batch;
  int rejected = 0, loaded = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    std::vector<std::string> garbage = records;
    const int changes = 1 + static_cast<int>(rng.uniform_index(3));
    for (int c = 0; c < changes; ++c) {
      std::string& record = garbage[rng.uniform_index(garbage.size())];
      if (record.empty()) continue;
      record[rng.uniform_index(record.size())] = static_cast<char>(rng.uniform_index(256));
    }
    try {
      load_records(restored, garbage);
    } catch (const std::runtime_error&) {
      ++rejected;
      ASSERT_EQ(restored.size(), 0u) << "trial " << trial << ": a failed load leaves the buffer empty";
      continue;
    }
    ++loaded;
    // Whatever the values, sampling and adding stay inside the buffer (run under ASan).
    if (restored.sampleable() > 0) restored.sample(64, rng, batch);
    StepSource::Options more_options = options;
    more_options.actors = 5;  // actors 3 and 4 are new streams, whose steps are accepted
    StepSource more(more_options, 100 + static_cast<std::uint64_t>(trial));
    for (int i = 0; i < 400; ++i) restored.add(more.next());
    if (restored.sampleable() > 0) restored.sample(64, rng, batch);
  }
  std::printf("garbage records: %d refused, %d loaded\n", rejected, loaded);
  EXPECT_GT(rejected, 100) << "structure checks should refuse many changes";
  EXPECT_GT(loaded, 100) << "changes of stored values load";
}

TEST(ReplayBuffer, MalformedRecordsAreRejectedAndCountedByReason) {
  ReplayBuffer buffer(100, 32);
  auto step_of = [](std::uint64_t episode, std::uint32_t t) {
    StepRecord s;
    s.actor_id = 1;
    s.env_id = 2;
    s.episode_id = episode;
    s.step_in_episode = t;
    return s;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  auto expect_rejected = [&](const StepRecord& s, const std::uint64_t& counter, const char* reason) {
    const std::uint64_t before = counter;
    const std::size_t size = buffer.size();
    EXPECT_FALSE(buffer.add(s)) << reason;
    EXPECT_EQ(counter, before + 1) << reason << " counter";
    EXPECT_EQ(buffer.size(), size) << reason << ": nothing stored";
  };
  const RejectionCounts& r = buffer.rejections();

  StepRecord s = step_of(5, 0);
  s.actor_state[3] = nan;
  expect_rejected(s, r.non_finite, "NaN actor state");
  s = step_of(5, 0);
  s.critic_observation[29] = inf;
  expect_rejected(s, r.non_finite, "infinite critic observation");
  s = step_of(5, 0);
  s.reward = nan;
  expect_rejected(s, r.non_finite, "NaN reward");
  s = step_of(5, 0);
  s.terminated = true;
  s.next_critic_observation[0] = nan;
  expect_rejected(s, r.non_finite, "NaN next state of a final step");
  s = step_of(5, 0);
  s.action[2] = 1.5f;
  expect_rejected(s, r.action_out_of_range, "action 1.5");
  s = step_of(5, 0);
  s.action[0] = nan;
  expect_rejected(s, r.non_finite, "NaN action");
  s = step_of(5, 0);
  s.initial_history_action = -2;
  expect_rejected(s, r.action_out_of_range, "initial history action -2");
  s = step_of(5, 0);
  s.terminated = s.truncated = true;
  expect_rejected(s, r.terminated_and_truncated, "both flags");
  expect_rejected(step_of(5, 3), r.episode_start_missing, "first step 3");

  // Next state values of a step that does not end its episode are not used: NaN there is fine.
  s = step_of(5, 0);
  s.next_actor_state[0] = nan;
  ASSERT_TRUE(buffer.add(s));
  ASSERT_TRUE(buffer.add(step_of(5, 1)));
  expect_rejected(step_of(5, 1), r.step_repeat, "repeated step 1");
  expect_rejected(step_of(5, 0), r.step_repeat, "repeated step 0");
  expect_rejected(step_of(5, 3), r.step_gap, "step 3 after step 1");
  s = step_of(5, 2);
  s.initial_history_action = 0.5f;
  expect_rejected(s, r.history_action_mismatch, "initial history action changed");
  s = step_of(5, 2);
  s.terminated = true;
  ASSERT_TRUE(buffer.add(s));
  expect_rejected(step_of(5, 3), r.step_after_episode_end, "step after the terminated step");
  expect_rejected(step_of(4, 0), r.stale_episode, "older episode");
  expect_rejected(step_of(6, 1), r.episode_start_missing, "new episode from step 1");
  ASSERT_TRUE(buffer.add(step_of(6, 0)));
  EXPECT_EQ(buffer.episodes_cut_short(), 0u);
  ASSERT_TRUE(buffer.add(step_of(8, 0)));
  EXPECT_EQ(buffer.episodes_cut_short(), 1u) << "episode 6 ended without a final step";

  // Another stream is independent of this one.
  StepRecord other = step_of(0, 0);
  other.env_id = 3;
  EXPECT_TRUE(buffer.add(other));
  EXPECT_EQ(buffer.size(), 6u);
  EXPECT_EQ(buffer.sampleable(), 3u) << "episode 5's three steps";
  EXPECT_EQ(r.total(), 16u);
  EXPECT_EQ(r.as_map().at("non_finite"), 5u);
  EXPECT_EQ(r.as_map().size(), 9u);

  EXPECT_THROW(ReplayBuffer(0, 32), std::invalid_argument);
  EXPECT_THROW(ReplayBuffer(10, -1), std::invalid_argument);
}

// Resident memory of this process [MB] (/proc/self/statm: pages).
double resident_mb() {
  std::ifstream statm("/proc/self/statm");
  std::size_t total = 0, resident = 0;
  statm >> total >> resident;
  return static_cast<double>(resident) * static_cast<double>(::sysconf(_SC_PAGESIZE)) / 1e6;
}

// A new buffer leaves its state array (48 floats a step) unwritten, so construction is cheap;
// populate_pages maps it without changing what is stored: the same steps come back, and adding
// goes on.
TEST(ReplayBuffer, StatePagesAreMappedOnlyWhenPopulatedOrWritten) {
  const std::size_t capacity = 400000;
  const double state_mb = static_cast<double>(capacity) * 48 * sizeof(float) / 1e6;  // 76.8 MB
  const double before = resident_mb();
  ReplayBuffer buffer(capacity, 32);
  const double constructed = resident_mb();
  EXPECT_LT(constructed - before, 0.5 * state_mb) << "resident MB added by the constructor";
  StepSource steps(StepSource::Options{}, 7);
  for (int i = 0; i < 2000; ++i) ASSERT_TRUE(buffer.add(steps.next()));
  std::vector<std::size_t> positions(buffer.sampleable());
  for (std::size_t i = 0; i < positions.size(); ++i) positions[i] = i;
  Batch stored, again;
  buffer.gather(positions, stored);
  if (!buffer.populate_pages()) GTEST_SKIP() << "this kernel has no MADV_POPULATE_WRITE";
  // A host's memory reclaimer (the test machines run DAMON's pageout scheme) may take back
  // pages that were mapped and not touched since, so populating (idempotent) is tried up to three
  // times; a populate_pages that maps nothing fails all three.
  double added_mb = resident_mb() - constructed;
  for (int attempt = 1; attempt < 3 && added_mb <= 0.9 * state_mb; ++attempt) {
    ASSERT_TRUE(buffer.populate_pages());
    added_mb = std::max(added_mb, resident_mb() - constructed);
  }
  EXPECT_GT(added_mb, 0.9 * state_mb) << "resident MB added by populate_pages (best of three)";
  buffer.gather(positions, again);
  EXPECT_EQ(stored.critic_observation, again.critic_observation) << "critic observations after populate_pages";
  EXPECT_EQ(stored.actor_observation, again.actor_observation) << "actor observations after populate_pages";
  EXPECT_EQ(stored.next_actor_observation, again.next_actor_observation);
  for (int i = 0; i < 2000; ++i) ASSERT_TRUE(buffer.add(steps.next())) << "adding after populate_pages";
}

TEST(ReplayBuffer, FullMillionStepBufferFitsTheMemoryBudget) {
  // The paper's configuration (an empty run config) and one stream of 500-step truncated
  // episodes (FACTS section 4).
  ReplayBuffer buffer = ReplayBuffer::from_config(config::RunConfig{});
  ASSERT_EQ(buffer.capacity(), 1000000u) << "td3.replay_capacity default";
  ASSERT_EQ(buffer.action_history_length(), 32) << "environment.action_history_length default";
  StepRecord step;
  for (std::uint32_t i = 0; i < 1000000; ++i) {
    step.episode_id = i / 500;
    step.step_in_episode = i % 500;
    step.truncated = step.step_in_episode == 499;
    step.actor_state[0] = static_cast<float>(i);
    step.critic_observation[0] = static_cast<float>(i);
    ASSERT_TRUE(buffer.add(step)) << "step " << i;
  }
  EXPECT_EQ(buffer.size(), 1000000u);
  EXPECT_EQ(buffer.sampleable(), 1000000u) << "nothing overwritten, every episode complete";
  const double megabytes = static_cast<double>(buffer.memory_bytes()) / 1e6;
  EXPECT_LT(megabytes, 260.0) << "memory of a full 1,000,000-step buffer [MB]";
  std::printf("full 1,000,000-step replay buffer: %.1f MB\n", megabytes);
}

}  // namespace
}  // namespace l2f::learner
