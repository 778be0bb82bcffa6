// Networks (common/include/l2f/nn): gradients of every layer type and of a full MLP against
// central finite differences in double precision, fast tanh, initialization, Adam against hand
// values, Polyak averaging, and the worker team.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "l2f/nn/mlp.hpp"
#include "l2f/nn/optimizer.hpp"
#include "l2f/nn/parallel.hpp"
#include "../support/random_matrix.hpp"

namespace l2f::nn {
namespace {

using MatrixD = Eigen::MatrixXd;
using VectorD = Eigen::VectorXd;

using test::random_matrix;

// L = sum(G .* f(x)) for a fixed random G: dL/d(output) = G.
double loss(const Mlp<double>& net, const MatrixD& x, const MatrixD& g) {
  MlpWorkspace<double> ws;
  return (net.forward(x, ws).array() * g.array()).sum();
}

// Checks backward() against central differences of loss() for every parameter and every input.
void expect_gradients_match(Mlp<double> net, const MatrixD& x, Rng& rng, const char* what) {
  const MatrixD g = random_matrix(net.output_size(), x.cols(), rng, 1.0);
  MlpWorkspace<double> ws;
  net.forward(x, ws);
  VectorD parameter_gradient;
  MatrixD input_gradient;
  net.backward(x, ws, g, &parameter_gradient, false, &input_gradient);
  ASSERT_EQ(parameter_gradient.size(), net.parameter_count());
  ASSERT_EQ(input_gradient.rows(), net.input_size());
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < net.parameter_count(); ++i) {
    const double saved = net.parameters()[i];
    net.parameters()[i] = saved + h;
    const double up = loss(net, x, g);
    net.parameters()[i] = saved - h;
    const double down = loss(net, x, g);
    net.parameters()[i] = saved;
    const double numeric = (up - down) / (2 * h);
    EXPECT_NEAR(parameter_gradient[i], numeric, 1e-6 * (1 + std::abs(numeric)))
        << what << ": dL/dparameter[" << i << "] backward " << parameter_gradient[i] << " vs finite difference "
        << numeric;
  }
  MatrixD xp = x;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double saved = xp.data()[i];
    xp.data()[i] = saved + h;
    const double up = loss(net, xp, g);
    xp.data()[i] = saved - h;
    const double down = loss(net, xp, g);
    xp.data()[i] = saved;
    const double numeric = (up - down) / (2 * h);
    EXPECT_NEAR(input_gradient.data()[i], numeric, 1e-6 * (1 + std::abs(numeric)))
        << what << ": dL/dinput[" << i << "] backward " << input_gradient.data()[i] << " vs finite difference "
        << numeric;
  }
}

class LayerGradient : public ::testing::TestWithParam<Activation> {};

TEST_P(LayerGradient, MatchesFiniteDifferences) {
  Rng rng(11);
  Mlp<double> net(5, {{4, GetParam()}});
  net.initialize(rng);
  // Inputs of +-3 drive some pre-activations beyond fast tanh's clamp at +-3 (zero gradient).
  const MatrixD x = random_matrix(5, 7, rng, 3.0);
  expect_gradients_match(net, x, rng, activation_name(GetParam()));
}

INSTANTIATE_TEST_SUITE_P(EveryActivation, LayerGradient,
                         ::testing::Values(Activation::kTanh, Activation::kFastTanh, Activation::kRelu,
                                           Activation::kIdentity),
                         [](const auto& info) { return std::string(activation_name(info.param)); });

TEST(MlpGradient, FullNetworkOfMixedLayersMatchesFiniteDifferences) {
  Rng rng(12);
  Mlp<double> net(6, {{8, Activation::kTanh}, {7, Activation::kFastTanh}, {5, Activation::kRelu},
                      {3, Activation::kIdentity}});
  net.initialize(rng);
  expect_gradients_match(net, random_matrix(6, 9, rng, 1.5), rng, "mixed 6-8-7-5-3");
}

TEST(MlpGradient, PaperCriticShapeMatchesFiniteDifferences) {
  Rng rng(13);
  // The critic of FACTS section 4 at reduced width: tanh hidden layers, linear output.
  Mlp<double> net(34, {{16, Activation::kTanh}, {16, Activation::kTanh}, {1, Activation::kIdentity}});
  net.initialize(rng);
  expect_gradients_match(net, random_matrix(34, 3, rng, 1.0), rng, "critic 34-16-16-1");
}

TEST(MlpGradient, AccumulateAddsAndInputRowsSelectTheTail) {
  Rng rng(14);
  Mlp<double> net(6, {{5, Activation::kTanh}, {2, Activation::kIdentity}});
  net.initialize(rng);
  const MatrixD x = random_matrix(6, 4, rng, 1.0), g = random_matrix(2, 4, rng, 1.0);
  MlpWorkspace<double> ws;
  net.forward(x, ws);
  VectorD once, twice;
  MatrixD full, tail;
  net.backward(x, ws, g, &once, false, &full);
  net.backward(x, ws, g, &twice, true, &tail, 4);
  net.backward(x, ws, g, &twice, true, nullptr);
  EXPECT_LT((twice - 2 * once).cwiseAbs().maxCoeff(), 1e-12) << "two accumulated backward passes are twice one";
  ASSERT_EQ(tail.rows(), 2);
  EXPECT_LT((tail - full.bottomRows(2)).cwiseAbs().maxCoeff(), 1e-12) << "rows 4..5 of dL/dinput";
}

// A whole minibatch's gradient summed block by block has the bits of the blocks' gradients,
// each computed on its own columns, added in order (what a data-parallel update does): in float,
// at the paper critic's shape, whose one-row output layer Eigen multiplies as a matrix-vector
// product.
TEST(MlpGradient, ColumnBlocksGiveTheBitsOfSeparateSharesAddedInOrder) {
  Rng rng(15);
  Mlp<float> net(34, {{64, Activation::kTanh}, {64, Activation::kTanh}, {1, Activation::kIdentity}});
  net.initialize(rng);
  const Eigen::MatrixXf x = random_matrix(34, 256, rng, 1.0).cast<float>();
  const Eigen::MatrixXf g = random_matrix(1, 256, rng, 1.0).cast<float>();
  for (const std::vector<Eigen::Index>& blocks : {std::vector<Eigen::Index>{128, 128}, {100, 56, 100}}) {
    MlpWorkspace<float> whole;
    net.forward(x, whole);
    Eigen::VectorXf blocked;
    net.backward(x, whole, g, &blocked, false, nullptr, 0, blocks);
    Eigen::VectorXf summed;
    Eigen::Index first = 0;
    for (const Eigen::Index columns : blocks) {
      const Eigen::MatrixXf xs = x.middleCols(first, columns), gs = g.middleCols(first, columns);
      MlpWorkspace<float> share;
      net.forward(xs, share);
      Eigen::VectorXf part;
      net.backward(xs, share, gs, &part, false, nullptr);
      if (first == 0)
        summed = part;
      else
        summed += part;
      first += columns;
    }
    const auto differing = (blocked.array() != summed.array()).count();
    EXPECT_EQ(differing, 0) << "parameter gradient entries that differ from the shares' sum, blocks of "
                            << blocks.size() << ": " << differing << " of " << summed.size();
  }
  MlpWorkspace<float> ws;
  net.forward(x, ws);
  Eigen::VectorXf gradient;
  const std::vector<Eigen::Index> short_blocks{128, 100}, empty_block{256, 0};
  EXPECT_THROW(net.backward(x, ws, g, &gradient, false, nullptr, 0, short_blocks), std::invalid_argument);
  EXPECT_THROW(net.backward(x, ws, g, &gradient, false, nullptr, 0, empty_block), std::invalid_argument);
}

TEST(FastTanh, MatchesTheRationalFormAndSaturatesAtThree) {
  Eigen::ArrayXd z(7), y(7);
  z << -10, -3, -1, 0, 0.5, 3, 10;
  apply_activation<double>(Activation::kFastTanh, z, y);
  const double expected_half = 0.5 * (27 + 0.25) / (27 + 9 * 0.25);
  EXPECT_DOUBLE_EQ(y[0], -1.0);
  EXPECT_DOUBLE_EQ(y[1], -1.0);
  EXPECT_NEAR(y[2], -28.0 / 36.0, 1e-15);
  EXPECT_DOUBLE_EQ(y[3], 0.0);
  EXPECT_NEAR(y[4], expected_half, 1e-15);
  EXPECT_DOUBLE_EQ(y[5], 1.0);
  EXPECT_DOUBLE_EQ(y[6], 1.0);
  for (double x = -4; x <= 4; x += 0.01) {
    Eigen::ArrayXd a(1), b(1);
    a << x;
    apply_activation<double>(Activation::kFastTanh, a, b);
    EXPECT_NEAR(b[0], std::tanh(x), 0.025) << "fast tanh close to tanh at x = " << x;
  }
}

TEST(MlpInit, UniformWithinOneOverSqrtFanIn) {
  Rng rng(15);
  Mlp<float> net(146, {{64, Activation::kTanh}, {64, Activation::kTanh}, {4, Activation::kTanh}});
  net.initialize(rng);
  EXPECT_EQ(net.parameter_count(), 146 * 64 + 64 + 64 * 64 + 64 + 64 * 4 + 4);
  for (int l = 0; l < net.layer_count(); ++l) {
    const float bound = 1.0f / std::sqrt(float(net.layer(l).input_size));
    const float w = net.weights(l).cwiseAbs().maxCoeff(), b = net.biases(l).cwiseAbs().maxCoeff();
    EXPECT_LE(w, bound) << "layer " << l << " weight magnitude";
    EXPECT_LE(b, bound) << "layer " << l << " bias magnitude";
    EXPECT_GT(w, 0.9f * bound) << "layer " << l << " weights span the range";
    EXPECT_NEAR(net.weights(l).mean(), 0.0f, 0.1f * bound) << "layer " << l << " weights centred";
  }
  Rng same(15);
  Mlp<float> again(146, {{64, Activation::kTanh}, {64, Activation::kTanh}, {4, Activation::kTanh}});
  again.initialize(same);
  EXPECT_EQ(again.parameters(), net.parameters()) << "same seed, same network";
}

TEST(MlpForward, FloatMatchesDoubleAndFunctionWrapsIt) {
  Rng rng(16);
  Mlp<double> d(10, {{12, Activation::kTanh}, {3, Activation::kTanh}});
  d.initialize(rng);
  Mlp<float> f(10, {{12, Activation::kTanh}, {3, Activation::kTanh}});
  f.parameters() = d.parameters().cast<float>();
  const MatrixD x = random_matrix(10, 5, rng, 1.0);
  MlpWorkspace<double> wd;
  MlpWorkspace<float> wf;
  const MatrixD yd = d.forward(x, wd);
  const Eigen::MatrixXf yf = f.forward(x.cast<float>(), wf);
  EXPECT_LT((yf.cast<double>() - yd).cwiseAbs().maxCoeff(), 1e-5) << "float vs double forward";
  MlpFunction function(f);
  Eigen::MatrixXf out(3, 5);
  function(x.cast<float>(), out);
  EXPECT_EQ(out, yf) << "MlpFunction is the forward pass";
  // Each column is independent of the others: one column alone gives the same output.
  const Eigen::MatrixXf one = f.forward(x.cast<float>().col(2), wf);
  EXPECT_LT((one - yf.col(2)).cwiseAbs().maxCoeff(), 1e-6f) << "column 2 alone vs in the batch";
}

// tanh and identity layers compute y in place of z (their derivatives read y alone); fast tanh
// and ReLU keep z. Every layer's output must still be f(W x + b) of the layer below.
TEST(MlpForward, KeepsThePreActivationOnlyWhereTheDerivativeReadsIt) {
  Rng rng(21);
  Mlp<double> net(4, {{6, Activation::kTanh}, {5, Activation::kFastTanh}, {5, Activation::kRelu},
                      {3, Activation::kIdentity}});
  net.initialize(rng);
  const MatrixD x = random_matrix(4, 7, rng, 2.0);
  MlpWorkspace<double> ws;
  net.forward(x, ws);
  const std::vector<bool> kept{false, true, true, false};
  MatrixD below = x;
  for (int l = 0; l < net.layer_count(); ++l) {
    const auto li = static_cast<std::size_t>(l);
    EXPECT_EQ(ws.pre_activation[li].size() > 0, kept[li]) << "layer " << l << " keeps z";
    const MatrixD z = (net.weights(l) * below).colwise() + net.biases(l);
    MatrixD y(z.rows(), z.cols());
    auto y_array = y.array();
    apply_activation<double>(net.layer(l).activation, z.array(), y_array);
    EXPECT_LT((ws.output[li] - y).cwiseAbs().maxCoeff(), 1e-12) << "layer " << l << " output vs f(W x + b)";
    if (kept[li]) {
      EXPECT_LT((ws.pre_activation[li] - z).cwiseAbs().maxCoeff(), 1e-12) << "layer " << l << " z";
    }
    below = y;
  }
}

TEST(MlpForward, RejectsAWrongInputSize) {
  Mlp<float> f(10, {{3, Activation::kTanh}});
  MlpWorkspace<float> ws;
  EXPECT_THROW(f.forward(Eigen::MatrixXf::Zero(9, 2), ws), std::invalid_argument);
  EXPECT_THROW(Mlp<float>(0, {{3, Activation::kTanh}}), std::invalid_argument);
  EXPECT_THROW(Mlp<float>(3, {{0, Activation::kTanh}}), std::invalid_argument);
}

TEST(Adam, TwoStepsMatchHandValues) {
  AdamParameters p;
  p.learning_rate = 0.1;
  p.beta1 = 0.9;
  p.beta2 = 0.999;
  p.epsilon = 1e-7;
  Adam<double> adam(2, p);
  VectorD theta(2), g1(2), g2(2);
  theta << 1.0, -2.0;
  g1 << 0.5, -4.0;
  g2 << -1.0, 2.0;
  adam.step(theta, g1);
  // Step 1: m = 0.1 g, v = 0.001 g^2, m_hat = g, v_hat = g^2: theta -= lr g / (|g| + eps).
  EXPECT_NEAR(theta[0], 1.0 - 0.1 * 0.5 / (0.5 + 1e-7), 1e-12);
  EXPECT_NEAR(theta[1], -2.0 + 0.1 * 4.0 / (4.0 + 1e-7), 1e-12);
  adam.step(theta, g2);
  // Step 2 by hand for coordinate 0: m = 0.9 * 0.05 + 0.1 * -1 = -0.055, v = 0.999 * 0.00025 +
  // 0.001 * 1 = 0.00124975; m_hat = -0.055 / 0.19, v_hat = 0.00124975 / 0.001999.
  const double m0 = -0.055 / 0.19, v0 = 0.00124975 / (1 - 0.999 * 0.999);
  const double expected0 = 1.0 - 0.1 * 0.5 / (0.5 + 1e-7) - 0.1 * m0 / (std::sqrt(v0) + 1e-7);
  EXPECT_NEAR(theta[0], expected0, 1e-12) << "second Adam step, coordinate 0";
  // Coordinate 1: m = 0.9 * -0.4 + 0.1 * 2 = -0.16, v = 0.999 * 0.016 + 0.001 * 4 = 0.019984.
  const double m1 = -0.16 / 0.19, v1 = 0.019984 / (1 - 0.999 * 0.999);
  const double expected1 = -2.0 + 0.1 * 4.0 / (4.0 + 1e-7) - 0.1 * m1 / (std::sqrt(v1) + 1e-7);
  EXPECT_NEAR(theta[1], expected1, 1e-12) << "second Adam step, coordinate 1";
  EXPECT_EQ(adam.step_count(), 2u);
  EXPECT_NEAR(adam.first_moment()[0], -0.055, 1e-15);
  EXPECT_NEAR(adam.second_moment()[1], 0.019984, 1e-15);
}

TEST(Adam, RejectsMismatchedSizes) {
  Adam<float> adam(3, AdamParameters{});
  Eigen::VectorXf theta = Eigen::VectorXf::Zero(3), g = Eigen::VectorXf::Zero(2);
  EXPECT_THROW(adam.step(theta, g), std::invalid_argument);
}

// The learner's workers each step one range of the parameters (learner/src/td3.cpp): the parts
// must give exactly the bits of one whole step, over several steps, at the actor's size (not a
// multiple of the SIMD width, so the scalar tail is exercised too).
TEST(Adam, StepInAlignedRangesIsBitIdenticalToOneStep) {
  const Eigen::Index n = 13764;
  Adam<float> whole(n, AdamParameters{}), parts(n, AdamParameters{});
  Eigen::VectorXf theta_whole = Eigen::VectorXf::Random(n), theta_parts = theta_whole;
  const Eigen::Index split = (n / 2 + Adam<float>::kRangeAlignment - 1) / Adam<float>::kRangeAlignment *
                             Adam<float>::kRangeAlignment;
  for (int step = 0; step < 5; ++step) {
    const Eigen::VectorXf g = Eigen::VectorXf::Random(n) * float(1 + step);
    whole.step(theta_whole, g);
    const auto c = parts.advance();
    parts.update(c, theta_parts, g, split, n - split);
    parts.update(c, theta_parts, g, 0, split);
    for (Eigen::Index i = 0; i < n; ++i) {
      ASSERT_EQ(theta_parts[i], theta_whole[i]) << "parameter " << i << " after step " << step + 1;
      ASSERT_EQ(parts.second_moment()[i], whole.second_moment()[i]) << "second moment " << i;
    }
  }
  EXPECT_EQ(parts.step_count(), whole.step_count());
  EXPECT_THROW(parts.update(parts.advance(), theta_parts, Eigen::VectorXf::Zero(n), n - 4, 8), std::invalid_argument);
}

TEST(Polyak, MovesTheTargetByOneMinusPolyak) {
  Eigen::VectorXd target(3), online(3);
  target << 1, 2, 3;
  online << 11, -2, 3;
  polyak_update<double>(target, online, 0.995);
  EXPECT_NEAR(target[0], 0.995 * 1 + 0.005 * 11, 1e-15);
  EXPECT_NEAR(target[1], 0.995 * 2 - 0.005 * 2, 1e-15);
  EXPECT_NEAR(target[2], 3.0, 1e-15);
  polyak_update<double>(target, online, 0.0);
  EXPECT_EQ(target, online) << "polyak 0 copies the online network";
}

TEST(WorkerTeam, RunsEveryWorkerAndPropagatesErrors) {
  WorkerTeam team(2);
  std::vector<int> hits(2, 0);
  for (int round = 0; round < 1000; ++round) team.run([&](int w) { hits[static_cast<std::size_t>(w)] += 1; });
  EXPECT_EQ(hits[0], 1000);
  EXPECT_EQ(hits[1], 1000);
  EXPECT_THROW(team.run([](int w) {
    if (w == 1) throw std::runtime_error("worker 1 failed");
  }),
               std::runtime_error);
  std::atomic<int> after{0};
  team.run([&](int) { after.fetch_add(1); });
  EXPECT_EQ(after.load(), 2) << "the team keeps working after an error";
}

// Rounds of more shares than threads follow rounds of fewer: a helper late from one round must
// not run a share of the next one twice or count it in the wrong round.
TEST(WorkerTeam, RunsRoundsOfAnyShareCountExactlyOnceEach) {
  WorkerTeam team(2);
  std::vector<int> hits(9, 0);
  std::vector<int> expected(9, 0);
  for (int round = 0; round < 3000; ++round) {
    const int shares = round % 3 == 0 ? 9 : (round % 3 == 1 ? 1 : 2);
    std::atomic<int> ran{0};
    team.run(
        [&](int w) {
          hits[static_cast<std::size_t>(w)] += 1;
          ran.fetch_add(1);
        },
        shares);
    ASSERT_EQ(ran.load(), shares) << "shares run in round " << round;
    for (int w = 0; w < shares; ++w) expected[static_cast<std::size_t>(w)] += 1;
  }
  for (std::size_t w = 0; w < hits.size(); ++w) EXPECT_EQ(hits[w], expected[w]) << "runs of share " << w;
  int none = 0;
  team.run([&](int) { ++none; }, 0);
  EXPECT_EQ(none, 0) << "a round of no shares runs nothing";
  EXPECT_THROW(team.run([](int) {}, -1), std::invalid_argument);
}

}  // namespace
}  // namespace l2f::nn
