// The dense layers' float kernel (common/include/l2f/nn/dense_kernel.hpp): every coefficient is
// the documented chain of fused multiply-adds (so a column's bits depend on its own operands
// only, whatever the shape around it), both layouts of the second operand, the bias, every row
// and column remainder; and Mlp<float>, which runs its wide products through the kernel, against
// Mlp<double> forward and backward at the paper's shapes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "l2f/nn/dense_kernel.hpp"
#include "l2f/nn/mlp.hpp"
#include "l2f/rng.hpp"
#include "../support/random_matrix.hpp"

namespace l2f::nn {
namespace {

std::vector<float> random_values(std::size_t count, Rng& rng) {
  std::vector<float> v(count);
  for (auto& x : v) x = static_cast<float>(rng.uniform(-1, 1));
  return v;
}

struct Shape {
  int m, n, k;
};

// The chain of dense_kernel.hpp, one coefficient at a time with std::fma.
float chain(const Shape& s, const std::vector<float>& a, const std::vector<float>& b, bool transposed_b,
            const float* bias, int row, int column) {
  float c = bias != nullptr ? bias[row] : 0.0f;
  for (int i = 0; i < s.k; ++i) {
    const float bij = transposed_b ? b[static_cast<std::size_t>(i) * s.n + column]
                                   : b[static_cast<std::size_t>(column) * s.k + i];
    c = std::fma(a[static_cast<std::size_t>(i) * s.m + row], bij, c);
  }
  return c;
}

TEST(DenseKernel, EveryCoefficientIsItsFusedMultiplyAddChain) {
  if (!dense::kAvailable) GTEST_SKIP() << "built without AVX-512: Mlp uses Eigen's products";
  Rng rng(31);
  // Rows: below one register, one, one and a bit, a full block of 64, beyond it with a remainder.
  // Columns: every remainder of the 6-column block. Inner sizes: 1, odd, the critic's 34.
  const std::vector<Shape> shapes{{1, 1, 1},   {5, 7, 3},    {16, 6, 34},  {17, 13, 5},
                                  {64, 11, 64}, {70, 8, 146}, {130, 5, 2}, {64, 256, 34}};
  for (const auto& s : shapes) {
    for (const bool transposed_b : {false, true}) {
      for (const bool with_bias : {false, true}) {
        const auto a = random_values(static_cast<std::size_t>(s.m) * s.k, rng);
        const auto b = random_values(static_cast<std::size_t>(s.k) * s.n, rng);
        const auto bias = random_values(static_cast<std::size_t>(s.m), rng);
        // A leading dimension of C above m: the rows between stay untouched.
        const int ldc = s.m + 3;
        std::vector<float> c(static_cast<std::size_t>(ldc) * s.n, 42.0f);
        dense::multiply(s.m, s.n, s.k, a.data(), s.m, b.data(), transposed_b ? s.n : 1, transposed_b ? 1 : s.k,
                        with_bias ? bias.data() : nullptr, c.data(), ldc);
        int differing = 0;
        for (int j = 0; j < s.n; ++j) {
          for (int r = 0; r < s.m; ++r) {
            const float expected = chain(s, a, b, transposed_b, with_bias ? bias.data() : nullptr, r, j);
            const float got = c[static_cast<std::size_t>(j) * ldc + r];
            if (got != expected && differing++ < 3)
              ADD_FAILURE() << "C(" << r << ", " << j << ") of " << s.m << " x " << s.n << " x " << s.k
                            << (transposed_b ? ", B transposed" : "") << (with_bias ? ", bias" : "") << ": kernel "
                            << got << " vs chain " << expected;
          }
          for (int r = s.m; r < ldc; ++r)
            EXPECT_EQ(c[static_cast<std::size_t>(j) * ldc + r], 42.0f) << "padding row " << r << " was written";
        }
        EXPECT_EQ(differing, 0) << s.m << " x " << s.n << " x " << s.k << ": coefficients off their chain";
      }
    }
  }
}

TEST(DenseKernel, TanhEpilogueIsEigensTanhOfEachCoefficient) {
  if (!dense::kAvailable) GTEST_SKIP() << "built without AVX-512: Mlp uses Eigen's products";
  Rng rng(37);
  // Rows with and without a masked register; operands scaled so that coefficients reach tanh's
  // clamp (|z| near 8) and come near zero (its small-argument branch).
  const std::vector<Shape> shapes{{64, 13, 34}, {17, 7, 5}, {70, 6, 146}, {128, 9, 64}};
  for (const auto& s : shapes) {
    auto a = random_values(static_cast<std::size_t>(s.m) * s.k, rng);
    for (auto& x : a) x *= 12.0f;
    const auto b = random_values(static_cast<std::size_t>(s.k) * s.n, rng);
    const auto bias = random_values(static_cast<std::size_t>(s.m), rng);
    std::vector<float> z(static_cast<std::size_t>(s.m) * s.n), y(z.size());
    dense::multiply(s.m, s.n, s.k, a.data(), s.m, b.data(), 1, s.k, bias.data(), z.data(), s.m);
    dense::multiply(s.m, s.n, s.k, a.data(), s.m, b.data(), 1, s.k, bias.data(), y.data(), s.m,
                    dense::Epilogue::kTanh);
    // Eigen's coefficient-wise tanh over whole packets: the coefficients padded to a whole packet.
    const auto packet = static_cast<std::size_t>(Eigen::internal::packet_traits<float>::size);
    const auto padded = static_cast<Eigen::Index>((z.size() + packet - 1) / packet * packet);
    Eigen::ArrayXf expected = Eigen::ArrayXf::Zero(padded);
    expected.head(static_cast<Eigen::Index>(z.size())) = Eigen::Map<const Eigen::ArrayXf>(z.data(), z.size());
    expected = expected.tanh().eval();
    int differing = 0;
    float largest = 0;
    for (std::size_t i = 0; i < z.size(); ++i) {
      largest = std::max(largest, std::abs(z[i]));
      const float eigen = expected[static_cast<Eigen::Index>(i)];
      if (y[i] != eigen && differing++ < 3)
        ADD_FAILURE() << "tanh of C(" << i % s.m << ", " << i / s.m << ") = tanh(" << z[i] << ") of " << s.m << " x "
                      << s.n << " x " << s.k << ": kernel " << y[i] << " vs Eigen " << eigen;
    }
    EXPECT_EQ(differing, 0) << s.m << " x " << s.n << " x " << s.k << ": coefficients off Eigen's tanh";
    EXPECT_GT(largest, 8.0f) << "no coefficient of " << s.m << " x " << s.n << " x " << s.k << " reached tanh's clamp";
  }
}

TEST(DenseKernel, RejectsEmptyOperandsAndShortLeadingDimensions) {
  if (!dense::kAvailable) GTEST_SKIP() << "built without AVX-512";
  std::vector<float> a(16, 1.0f), b(16, 1.0f), c(16, 0.0f);
  EXPECT_THROW(dense::multiply(0, 1, 1, a.data(), 1, b.data(), 1, 1, nullptr, c.data(), 1), std::invalid_argument);
  EXPECT_THROW(dense::multiply(4, 1, 1, a.data(), 3, b.data(), 1, 1, nullptr, c.data(), 4), std::invalid_argument);
  EXPECT_THROW(dense::multiply(4, 1, 1, a.data(), 4, b.data(), 1, 1, nullptr, c.data(), 2), std::invalid_argument);
}

using test::random_matrix;

// Largest |float - double| relative to the largest |double|.
double relative_difference(const Eigen::MatrixXf& f, const Eigen::MatrixXd& d) {
  return (f.cast<double>() - d).cwiseAbs().maxCoeff() / std::max(1e-12, d.cwiseAbs().maxCoeff());
}

// The paper's actor and critic (FACTS section 4) in float, through the kernel, against the same
// networks in double (Eigen): forward outputs, parameter gradients, and input gradients of all
// rows and of a tail of at least 16 rows (the kernel's transposed-weights path).
TEST(DenseKernel, FloatNetworksMatchDoubleForwardAndBackward) {
  Rng rng(32);
  struct Net {
    int input;
    std::vector<LayerSpec> layers;
    int tail_first_row;
  };
  const std::vector<Net> nets{
      {146, {{64, Activation::kTanh}, {64, Activation::kTanh}, {4, Activation::kTanh}}, 100},
      {34, {{64, Activation::kTanh}, {64, Activation::kTanh}, {1, Activation::kIdentity}}, 30},
      {20, {{40, Activation::kFastTanh}, {17, Activation::kRelu}, {3, Activation::kIdentity}}, 2}};
  for (const auto& spec : nets) {
    Mlp<double> d(spec.input, spec.layers);
    d.initialize(rng);
    Mlp<float> f(spec.input, spec.layers);
    f.parameters() = d.parameters().cast<float>();
    // An odd batch: every column remainder of the kernel.
    const Eigen::MatrixXd x = random_matrix(spec.input, 37, rng);
    const Eigen::MatrixXd g = random_matrix(d.output_size(), 37, rng);
    MlpWorkspace<double> wd;
    MlpWorkspace<float> wf;
    const Eigen::MatrixXd yd = d.forward(x, wd);
    const Eigen::MatrixXf yf = f.forward(x.cast<float>(), wf);
    EXPECT_LT(relative_difference(yf, yd), 1e-5) << spec.input << "-input network: float vs double forward";
    Eigen::VectorXd pd;
    Eigen::MatrixXd id, tail_d;
    d.backward(x, wd, g, &pd, false, &id);
    d.backward(x, wd, g, nullptr, false, &tail_d, spec.tail_first_row);
    Eigen::VectorXf pf;
    Eigen::MatrixXf i_f, tail_f;
    f.backward(x.cast<float>(), wf, g.cast<float>(), &pf, false, &i_f);
    f.backward(x.cast<float>(), wf, g.cast<float>(), nullptr, false, &tail_f, spec.tail_first_row);
    EXPECT_LT(relative_difference(pf, pd), 1e-4) << spec.input << "-input network: parameter gradient";
    EXPECT_LT(relative_difference(i_f, id), 1e-4) << spec.input << "-input network: input gradient";
    ASSERT_EQ(tail_f.rows(), spec.input - spec.tail_first_row);
    EXPECT_LT((tail_f - i_f.bottomRows(tail_f.rows())).cwiseAbs().maxCoeff(), 1e-6f)
        << spec.input << "-input network: the tail is those rows of the whole input gradient";
    EXPECT_LT(relative_difference(tail_f, tail_d), 1e-4) << spec.input << "-input network: tail input gradient";
  }
}

// A column of a forward pass has the same bits alone as in a batch of 256, through layers that
// all use the kernel; and the paper actor's outputs (its 4-row output layer is Eigen's) have the
// same bits in a share of 128 columns as in the whole minibatch: what lets a minibatch be split
// into shares.
TEST(DenseKernel, AColumnHasItsBitsWhateverTheBatchAroundIt) {
  Rng rng(33);
  const Eigen::MatrixXf x = random_matrix(146, 256, rng).cast<float>();
  Mlp<float> wide(146, {{64, Activation::kTanh}, {64, Activation::kTanh}, {16, Activation::kTanh}});
  wide.initialize(rng);
  MlpWorkspace<float> batch, alone;
  const Eigen::MatrixXf y = wide.forward(x, batch);
  // Eigen multiplies a single column another way (a matrix-vector product): kernel builds only.
  for (const Eigen::Index column : {0, 5, 6, 131, 255}) {
    if (!dense::kAvailable) break;
    const Eigen::MatrixXf one = wide.forward(x.col(column), alone);
    EXPECT_EQ(one, y.col(column)) << "column " << column << " alone vs in the batch";
  }
  Mlp<float> actor(146, {{64, Activation::kTanh}, {64, Activation::kTanh}, {4, Activation::kTanh}});
  actor.initialize(rng);
  const Eigen::MatrixXf whole = actor.forward(x, batch);
  const Eigen::MatrixXf share = actor.forward(x.middleCols(128, 128), alone);
  EXPECT_EQ(share, whole.middleCols(128, 128)) << "the second share of 128 columns vs the whole minibatch";
}

}  // namespace
}  // namespace l2f::nn
