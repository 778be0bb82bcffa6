// TD3 updates (learner/include/l2f/learner/td3.hpp, FACTS.md section 4).
#include "l2f/learner/td3.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "l2f/config.hpp"
#include "l2f/environment.hpp"

namespace l2f::learner {

UpdateRound run_owed_updates(Td3& td3, const ReplayBuffer& replay, const UpdateSchedule& schedule,
                             std::uint64_t inserted_steps, bool reuse_critic_batch) {
  UpdateRound round;
  if (replay.sampleable() == 0) return round;
  if (td3.critic_updates() < schedule.critic_updates_due(inserted_steps)) {
    round.critic_stats = td3.update_critic(replay);
    round.critic = true;
  }
  if (td3.actor_updates() < schedule.actor_updates_due(inserted_steps)) {
    // Reusing the batch only right after its critic update keeps a resumed run exact (batches
    // are not checkpointed).
    round.actor_stats = round.critic && reuse_critic_batch && td3.actor_may_reuse_critic_batch()
                            ? td3.update_actor_on_critic_batch()
                            : td3.update_actor(replay);
    round.actor = true;
  }
  return round;
}

int run_all_owed_updates(Td3& td3, const ReplayBuffer& replay, const UpdateSchedule& schedule,
                         std::uint64_t inserted_steps, bool reuse_critic_batch) {
  int rounds = 0;
  while (run_owed_updates(td3, replay, schedule, inserted_steps, reuse_critic_batch).any()) ++rounds;
  return rounds;
}

namespace {

std::vector<nn::LayerSpec> hidden_layers(const config::NetworkConfig& net) {
  std::vector<nn::LayerSpec> layers;
  for (std::uint32_t i = 0; i < net.hidden_layers(); ++i)
    layers.push_back({static_cast<int>(net.hidden_width()), nn::activation_from_index(net.hidden_activation())});
  return layers;
}

// The shares `workers` threads run, checked before the team starts its threads: they must fit
// the minibatch.
int checked_share_count(const config::Td3Config& td3, int workers) {
  if (workers < 1) throw std::invalid_argument("Td3: " + std::to_string(workers) + " workers, need at least 1");
  const auto shares = std::max<std::uint64_t>(td3.update_shares(), static_cast<std::uint64_t>(workers));
  if (td3.batch_size() < shares)
    throw std::invalid_argument("Td3: batch_size " + std::to_string(td3.batch_size()) + " below the share count " +
                                std::to_string(shares) + " (td3.update_shares and the worker count)");
  return static_cast<int>(shares);
}

}  // namespace

double scheduled_learning_rate(const config::Td3Config& td3, std::uint64_t step) {
  return config::linear_decay(td3.learning_rate(), td3.final_learning_rate_fraction(),
                              td3.learning_rate_decay_start_steps(), td3.learning_rate_decay_end_steps(), step);
}

double scheduled_target_policy_noise_std(const config::Td3Config& td3, std::uint64_t step) {
  return config::linear_decay(td3.target_policy_noise_std(), td3.final_target_policy_noise_fraction(),
                              td3.target_policy_noise_decay_start_steps(), td3.target_policy_noise_decay_end_steps(),
                              step);
}

nn::Mlp<float> make_actor(const config::Td3Config& td3, int actor_observation_size) {
  auto layers = hidden_layers(td3.actor());
  layers.push_back({layout::kActionSize, nn::Activation::kTanh});
  return nn::Mlp<float>(actor_observation_size, layers);
}

nn::Mlp<float> make_critic(const config::Td3Config& td3, int critic_observation_size) {
  auto layers = hidden_layers(td3.critic());
  layers.push_back({1, nn::Activation::kIdentity});
  return nn::Mlp<float>(critic_observation_size + layout::kActionSize, layers);
}

// Everything one minibatch share needs for its part of an update, sized on first use.
struct Td3::Share {
  Rng rng;
  Batch batch;
  nn::MlpWorkspace<float> actor_workspace, target_actor_workspace;
  std::array<nn::MlpWorkspace<float>, 2> critic_workspace, target_critic_workspace;
  Matrix noise;              // (4 x share) target-policy noise
  Matrix critic_input;       // ((30 + 4) x share): [critic observation; action]
  Matrix next_critic_input;  // ((30 + 4) x share): [next critic observation; smoothed a']
  RowVector targets;         // (1 x share) y
  RowVector value_gradient;  // (1 x share) dL/dQ
  Matrix action_gradient;    // (4 x share) dL/da through Q1 (and Q2, actor_objective_mean_of_critics)
  Matrix second_action_gradient;  // (4 x share) dL/da through Q2 alone, before the sum
  std::array<Eigen::VectorXf, 2> critic_gradient;
  Eigen::VectorXf actor_gradient;
  std::array<double, 2> critic_loss_sum{};
  double target_sum = 0;
  double actor_loss_sum = 0;
};

Td3::Td3(const config::Td3Config& td3, int actor_observation_size, int critic_observation_size, std::uint64_t seed,
         int workers)
    : config_(td3),
      schedule_(UpdateSchedule::from_config(td3)),
      critic_observation_size_(critic_observation_size),
      actor_(make_actor(td3, actor_observation_size)),
      critics_{make_critic(td3, critic_observation_size), make_critic(td3, critic_observation_size)},
      share_count_(checked_share_count(td3, workers)),
      team_(workers) {
  Rng init = Rng::derived(seed, 0);
  actor_.initialize(init);
  critics_[0].initialize(init);
  critics_[1].initialize(init);
  actor_target_ = actor_;
  critic_targets_ = critics_;
  const nn::AdamParameters adam{td3.learning_rate(), td3.adam_beta1(), td3.adam_beta2(), td3.adam_epsilon()};
  actor_optimizer_ = nn::Adam<float>(actor_.parameter_count(), adam);
  for (int i = 0; i < 2; ++i) critic_optimizers_[static_cast<std::size_t>(i)] = nn::Adam<float>(critics_[0].parameter_count(), adam);
  for (int s = 0; s < share_count_; ++s) {
    shares_.push_back(std::make_unique<Share>());
    shares_.back()->rng = Rng::derived(seed, 1 + static_cast<std::uint64_t>(s));
    share_columns_.push_back(share(s));
  }
}

Td3::~Td3() = default;

Rng& Td3::share_rng(int s) { return shares_.at(static_cast<std::size_t>(s))->rng; }
const Rng& Td3::share_rng(int s) const { return shares_.at(static_cast<std::size_t>(s))->rng; }

void Td3::set_update_counts(std::uint64_t critic_updates, std::uint64_t actor_updates) {
  critic_updates_ = critic_updates;
  actor_updates_ = actor_updates;
}

Eigen::Index Td3::share(int s) const {
  const Eigen::Index batch = config_.batch_size(), n = share_count_;
  return batch / n + (s < batch % n ? 1 : 0);
}

Eigen::Index Td3::share_offset(int s) const {
  Eigen::Index offset = 0;
  for (int v = 0; v < s; ++v) offset += share(v);
  return offset;
}

std::pair<Eigen::Index, Eigen::Index> Td3::parameter_range(Eigen::Index parameters, int t) const {
  const Eigen::Index n = team_.size(), align = nn::Adam<float>::kRangeAlignment;
  const Eigen::Index chunk = ((parameters + n - 1) / n + align - 1) / align * align;
  const Eigen::Index begin = std::min(parameters, chunk * t);
  return {begin, std::min(parameters, begin + chunk) - begin};
}

void Td3::compute_targets(Share& k, const Batch& batch) {
  const Eigen::Index b = batch.reward.cols();
  const float clip = static_cast<float>(config_.target_policy_noise_clip());
  const int obs = critic_observation_size_;
  const Matrix& next_action = actor_target_.forward(batch.next_actor_observation, k.target_actor_workspace);
  k.next_critic_input.resize(obs + layout::kActionSize, b);
  k.next_critic_input.topRows(obs) = batch.next_critic_observation;
  k.next_critic_input.bottomRows(layout::kActionSize) =
      (next_action.array() + k.noise.array().max(-clip).min(clip)).max(-1.0f).min(1.0f).matrix();
  const Matrix& q1 = critic_targets_[0].forward(k.next_critic_input, k.target_critic_workspace[0]);
  const Matrix& q2 = critic_targets_[1].forward(k.next_critic_input, k.target_critic_workspace[1]);
  const float gamma = static_cast<float>(config_.discount());
  // Termination grounds the value at zero; truncation (time limit) bootstraps (FACTS section 3).
  k.targets = batch.reward.array() +
              gamma * (1.0f - batch.terminated.array()) * q1.row(0).array().min(q2.row(0).array());
}

void Td3::critic_targets(const Batch& batch, const Matrix& noise, RowVector& targets) {
  if (noise.rows() != layout::kActionSize || noise.cols() != batch.reward.cols())
    throw std::invalid_argument("Td3::critic_targets: noise is not 4 x batch");
  Share& k = *shares_[0];
  k.noise = noise;
  compute_targets(k, batch);
  targets = k.targets;
}

CriticUpdateStats Td3::update_critic(const ReplayBuffer& replay) {
  const double learning_rate = config_.learning_rate_decay_actor_only()
                                   ? config_.learning_rate()
                                   : scheduled_learning_rate(config_, schedule_.critic_update_step(critic_updates_));
  for (auto& optimizer : critic_optimizers_) optimizer.set_learning_rate(learning_rate);
  if (team_.size() <= 2 && !data_parallel_critic_update_)
    critic_step_by_critic(replay);
  else
    critic_step_data_parallel(replay);
  ++critic_updates_;
  const float total = static_cast<float>(config_.batch_size());
  CriticUpdateStats stats;
  for (const auto& k : shares_) {
    stats.loss[0] += k->critic_loss_sum[0] / total;
    stats.loss[1] += k->critic_loss_sum[1] / total;
    stats.mean_target += k->target_sum / total;
  }
  last_critic_stats_ = stats;
  return stats;
}

void Td3::sample_share(Share& k, const ReplayBuffer& replay, Eigen::Index share_columns) const {
  const ReplayBuffer::RecentDraw recent{
      static_cast<std::size_t>(std::lround(config_.recent_sample_fraction() * static_cast<double>(share_columns))),
      config_.recent_sample_window_steps()};
  replay.sample(static_cast<std::size_t>(share_columns), recent, k.rng, k.batch);
}

void Td3::sample_with_targets(Share& k, const ReplayBuffer& replay, Eigen::Index share_columns) {
  sample_share(k, replay, share_columns);
  k.noise.resize(layout::kActionSize, share_columns);
  k.rng.fill_normal(k.noise.data(), static_cast<int>(k.noise.size()));
  k.noise *= static_cast<float>(
      scheduled_target_policy_noise_std(config_, schedule_.critic_update_step(critic_updates_)));
  compute_targets(k, k.batch);
  k.target_sum += k.targets.sum();
}

void Td3::critic_step_by_critic(const ReplayBuffer& replay) {
  const float total = static_cast<float>(config_.batch_size());
  const int obs = critic_observation_size_;
  const Eigen::Index batch = config_.batch_size();
  const bool minibatch_per_critic = config_.independent_minibatches();
  const std::size_t minibatches = minibatch_per_critic ? 2 : 1;
  for (std::size_t m = 0; m < minibatches; ++m) {
    whole_critic_input_[m].resize(obs + layout::kActionSize, batch);
    whole_targets_[m].resize(batch);
  }
  // The shares: minibatch, target-policy noise and targets y, into their columns of the whole.
  team_.run([&](int s) {
    Share& k = *shares_[static_cast<std::size_t>(s)];
    const Eigen::Index b = share(s), first = share_offset(s);
    k.target_sum = 0;
    for (std::size_t m = 0; m < minibatches; ++m) {
      sample_with_targets(k, replay, b);
      auto columns = whole_critic_input_[m].middleCols(first, b);
      columns.topRows(obs) = k.batch.critic_observation;
      columns.bottomRows(layout::kActionSize) = k.batch.action;
      whole_targets_[m].segment(first, b) = k.targets;
    }
    if (minibatch_per_critic) k.target_sum /= 2;
  }, share_count_);
  // The critics, one task each, over the whole minibatch: its gradient summed share by share,
  // then its Adam and Polyak steps.
  const float polyak = static_cast<float>(config_.polyak());
  team_.run([&](int critic) {
    const auto i = static_cast<std::size_t>(critic);
    const std::size_t m = minibatch_per_critic ? i : 0;
    const Matrix& q = critics_[i].forward(whole_critic_input_[m], whole_critic_workspace_[i]);
    RowVector& value_gradient = whole_value_gradient_[i];
    value_gradient = q.row(0) - whole_targets_[m];
    // Each share's squared TD error as the data-parallel update sums it: over a vector of its
    // own (a reused buffer, so the hot path does not allocate).
    RowVector& share_error = whole_share_error_[i];
    for (std::size_t v = 0, first = 0; v < shares_.size(); first += share_columns_[v], ++v) {
      share_error = value_gradient.segment(static_cast<Eigen::Index>(first), share_columns_[v]);
      shares_[v]->critic_loss_sum[i] = share_error.squaredNorm();
    }
    // d/dQ of the mean over the whole minibatch of (Q - y)^2.
    value_gradient *= 2.0f / total;
    critics_[i].backward(whole_critic_input_[m], whole_critic_workspace_[i], value_gradient,
                         &whole_critic_gradient_[i], false, nullptr, 0, share_columns_);
    critic_optimizers_[i].step(critics_[i].parameters(), whole_critic_gradient_[i]);
    nn::polyak_update<float>(critic_targets_[i].parameters(), critics_[i].parameters(), polyak);
  }, 2);
}

void Td3::critic_step_data_parallel(const ReplayBuffer& replay) {
  const float total = static_cast<float>(config_.batch_size());
  const int obs = critic_observation_size_;
  const bool minibatch_per_critic = config_.independent_minibatches();
  team_.run([&](int s) {
    Share& k = *shares_[static_cast<std::size_t>(s)];
    const Eigen::Index b = share(s);
    k.target_sum = 0;
    for (std::size_t i = 0; i < 2; ++i) {
      // Critic 0 samples the share, its target-policy noise and targets y; critic 1 trains on
      // the same unless td3.independent_minibatches gives it its own (the reference's TD3 loop;
      // both use the critic targets as they were before this update).
      if (i == 0 || minibatch_per_critic) {
        sample_with_targets(k, replay, b);
        k.critic_input.resize(obs + layout::kActionSize, b);
        k.critic_input.topRows(obs) = k.batch.critic_observation;
        k.critic_input.bottomRows(layout::kActionSize) = k.batch.action;
      }
      const Matrix& q = critics_[i].forward(k.critic_input, k.critic_workspace[i]);
      // d/dQ of the mean over the whole minibatch of (Q - y)^2.
      k.value_gradient = q.row(0) - k.targets;
      k.critic_loss_sum[i] = k.value_gradient.squaredNorm();
      k.value_gradient *= 2.0f / total;
      critics_[i].backward(k.critic_input, k.critic_workspace[i], k.value_gradient, &k.critic_gradient[i], false,
                           nullptr);
    }
    // The mean target over the minibatches drawn.
    if (minibatch_per_critic) k.target_sum /= 2;
  }, share_count_);
  // Sum the shares in share order, then step each critic (a task per critic).
  const float polyak = static_cast<float>(config_.polyak());
  team_.run([&](int critic) {
    const auto i = static_cast<std::size_t>(critic);
    Eigen::VectorXf& gradient = shares_[0]->critic_gradient[i];
    for (std::size_t v = 1; v < shares_.size(); ++v) gradient += shares_[v]->critic_gradient[i];
    critic_optimizers_[i].step(critics_[i].parameters(), gradient);
    nn::polyak_update<float>(critic_targets_[i].parameters(), critics_[i].parameters(), polyak);
  }, 2);
}

ActorUpdateStats Td3::update_actor(const ReplayBuffer& replay) { return actor_step(&replay); }

ActorUpdateStats Td3::update_actor_on_critic_batch() {
  if (critic_updates_ == 0) throw std::logic_error("Td3::update_actor_on_critic_batch before any critic update");
  return actor_step(nullptr);
}

ActorUpdateStats Td3::actor_step(const ReplayBuffer* replay) {
  const float total = static_cast<float>(config_.batch_size());
  const int obs = critic_observation_size_;
  team_.run([&](int s) {
    Share& k = *shares_[static_cast<std::size_t>(s)];
    const Eigen::Index b = share(s);
    if (replay != nullptr) sample_share(k, *replay, b);
    const Matrix& action = actor_.forward(k.batch.actor_observation, k.actor_workspace);
    k.critic_input.resize(obs + layout::kActionSize, b);
    k.critic_input.topRows(obs) = k.batch.critic_observation;
    k.critic_input.bottomRows(layout::kActionSize) = action;
    const Matrix& q = critics_[0].forward(k.critic_input, k.critic_workspace[0]);
    if (!config_.actor_objective_mean_of_critics()) {
      k.actor_loss_sum = -static_cast<double>(q.sum());
      // L = -mean Q1(s, actor(s)): dL/dQ = -1 / batch_size, then through Q1 to the action rows.
      k.value_gradient.setConstant(b, -1.0f / total);
      critics_[0].backward(k.critic_input, k.critic_workspace[0], k.value_gradient, nullptr, false,
                           &k.action_gradient, obs);
    } else {
      // L = -mean (Q1 + Q2) / 2 (td3.actor_objective_mean_of_critics): dL/dQi = -1 / (2 batch_size),
      // the action rows' gradients of both critics summed.
      const Matrix& q2 = critics_[1].forward(k.critic_input, k.critic_workspace[1]);
      k.actor_loss_sum = -0.5 * (static_cast<double>(q.sum()) + static_cast<double>(q2.sum()));
      k.value_gradient.setConstant(b, -0.5f / total);
      critics_[0].backward(k.critic_input, k.critic_workspace[0], k.value_gradient, nullptr, false,
                           &k.action_gradient, obs);
      critics_[1].backward(k.critic_input, k.critic_workspace[1], k.value_gradient, nullptr, false,
                           &k.second_action_gradient, obs);
      k.action_gradient += k.second_action_gradient;
    }
    actor_.backward(k.batch.actor_observation, k.actor_workspace, k.action_gradient, &k.actor_gradient, false,
                    nullptr);
  }, share_count_);
  // Sum the shares in share order, then Adam and Polyak: each thread takes one range of the
  // parameters (element-wise, so the same bits as one thread over all of them).
  actor_optimizer_.set_learning_rate(
      scheduled_learning_rate(config_, schedule_.actor_update_step(actor_updates_)));
  const auto coefficients = actor_optimizer_.advance();
  const float polyak = static_cast<float>(config_.polyak());
  team_.run([&](int t) {
    const auto [begin, count] = parameter_range(actor_.parameter_count(), t);
    auto gradient = shares_[0]->actor_gradient.segment(begin, count);
    for (std::size_t v = 1; v < shares_.size(); ++v) gradient += shares_[v]->actor_gradient.segment(begin, count);
    actor_optimizer_.update(coefficients, actor_.parameters(), shares_[0]->actor_gradient, begin, count);
    nn::polyak_update<float>(actor_target_.parameters().segment(begin, count),
                             actor_.parameters().segment(begin, count), polyak);
  });
  ++actor_updates_;
  ActorUpdateStats stats;
  for (const auto& k : shares_) stats.loss += k->actor_loss_sum / total;
  last_actor_stats_ = stats;
  return stats;
}

void Td3::act(const Matrix& actor_observations, Matrix& actions) {
  actions = actor_.forward(actor_observations, act_workspace_);
}

void Td3::act(const float* actor_observation, float* action) {
  const Eigen::Map<const Matrix> input(actor_observation, actor_.input_size(), 1);
  const Matrix& out = actor_.forward(input, act_workspace_);
  for (int i = 0; i < layout::kActionSize; ++i) action[i] = out(i, 0);
}

}  // namespace l2f::learner
