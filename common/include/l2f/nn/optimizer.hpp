// Adam with bias correction and Polyak averaging of target networks (FACTS.md section 4:
// lr 1e-3, betas 0.9 / 0.999, eps 1e-7, no weight decay; Polyak 0.995). Both act on the flat
// parameter vectors of l2f::nn::Mlp.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace l2f::nn {

struct AdamParameters {
  double learning_rate = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-7;
};

template <typename T>
class Adam {
 public:
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  Adam() = default;
  Adam(Eigen::Index parameter_count, const AdamParameters& parameters)
      : parameters_(parameters),
        first_moment_(Vector::Zero(parameter_count)),
        second_moment_(Vector::Zero(parameter_count)) {}

  // One step: m <- b1 m + (1 - b1) g, v <- b2 v + (1 - b2) g^2, and with t the step count after
  // this step, theta <- theta - lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps).
  void step(Eigen::Ref<Vector> theta, const Eigen::Ref<const Vector>& gradient) {
    check_sizes(theta.size(), gradient.size());
    update(advance(), theta, gradient, 0, theta.size());
  }

  // The coefficients of one step, fixed by its step count.
  struct StepCoefficients {
    T beta1, beta2, step_size, second_correction, epsilon;
  };
  // The same step in parts, e.g. one part per worker thread: advance() once, then update() over
  // disjoint ranges [begin, begin + count) that together cover every parameter. Each parameter
  // sees exactly step()'s arithmetic; ranges that start at multiples of kRangeAlignment (the
  // widest SIMD packet) keep even Eigen's packet/scalar split, so the result is bit-identical.
  static constexpr Eigen::Index kRangeAlignment = 16;
  StepCoefficients advance() {
    ++step_count_;
    const double t = static_cast<double>(step_count_);
    return {T(parameters_.beta1), T(parameters_.beta2),
            T(parameters_.learning_rate / (1.0 - std::pow(parameters_.beta1, t))),
            T(1.0 / (1.0 - std::pow(parameters_.beta2, t))), T(parameters_.epsilon)};
  }
  void update(const StepCoefficients& c, Eigen::Ref<Vector> theta, const Eigen::Ref<const Vector>& gradient,
              Eigen::Index begin, Eigen::Index count) {
    check_sizes(theta.size(), gradient.size());
    if (begin < 0 || count < 0 || begin + count > theta.size())
      throw std::invalid_argument("Adam::update: range outside the parameters");
    auto m = first_moment_.segment(begin, count).array();
    auto v = second_moment_.segment(begin, count).array();
    const auto g = gradient.segment(begin, count).array();
    m = c.beta1 * m + (T(1) - c.beta1) * g;
    v = c.beta2 * v + (T(1) - c.beta2) * g.square();
    theta.segment(begin, count).array() -= c.step_size * m / ((v * c.second_correction).sqrt() + c.epsilon);
  }

  const AdamParameters& parameters() const { return parameters_; }
  // For learning-rate schedules; the moments and the step count stay.
  void set_learning_rate(double learning_rate) { parameters_.learning_rate = learning_rate; }
  std::uint64_t step_count() const { return step_count_; }
  const Vector& first_moment() const { return first_moment_; }
  const Vector& second_moment() const { return second_moment_; }
  // Restores a saved state (checkpoints); throws std::invalid_argument on a size mismatch.
  void restore(const Vector& first_moment, const Vector& second_moment, std::uint64_t step_count) {
    if (first_moment.size() != first_moment_.size() || second_moment.size() != second_moment_.size())
      throw std::invalid_argument("Adam::restore: moment sizes differ from the network's");
    first_moment_ = first_moment;
    second_moment_ = second_moment;
    step_count_ = step_count;
  }

 private:
  void check_sizes(Eigen::Index theta, Eigen::Index gradient) const {
    if (theta != first_moment_.size() || gradient != first_moment_.size())
      throw std::invalid_argument("Adam::step: parameter, gradient and moment sizes differ");
  }

  AdamParameters parameters_;
  Vector first_moment_;
  Vector second_moment_;
  std::uint64_t step_count_ = 0;
};

// target <- polyak * target + (1 - polyak) * online (FACTS section 4: polyak 0.995).
template <typename T>
inline void polyak_update(Eigen::Ref<Eigen::Matrix<T, Eigen::Dynamic, 1>> target,
                          const Eigen::Ref<const Eigen::Matrix<T, Eigen::Dynamic, 1>>& online, T polyak) {
  if (target.size() != online.size()) throw std::invalid_argument("polyak_update: sizes differ");
  target.array() = polyak * target.array() + (T(1) - polyak) * online.array();
}

}  // namespace l2f::nn
