// Multi-layer perceptron over Eigen: dense layers y = f(W x + b), the batch as matrix columns
// (so every layer is one GEMM of (out x in) times (in x batch)), forward, backward to the
// parameters and to the input (the TD3 actor update goes through the critic: dQ/da).
//
// All parameters live in one flat vector, layer by layer: W column-major (out x in), then b
// (out). Adam, Polyak averaging, gradient sums, checkpoints and snapshots all work on that
// vector. Scalar type is a template parameter: float for training, double for the
// finite-difference tests. Explicitly instantiated for float and double (common/src/nn_mlp.cpp).
// The float networks' products with 16 or more rows of result run on the AVX-512 kernel of
// l2f/nn/dense_kernel.hpp where the build has it, the others on Eigen's.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "l2f/nn/activation.hpp"
#include "l2f/rng.hpp"

namespace l2f::nn {

struct LayerSpec {
  int output_size = 0;
  Activation activation = Activation::kTanh;
};

template <typename T>
class Mlp;

// Buffers of one forward/backward pass, sized once per batch shape: forward() resizes them only
// when the batch size or the network changes, so the hot path does not allocate.
template <typename T>
struct MlpWorkspace {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  // Per layer l: pre-activation z_l = W_l x_{l-1} + b_l and output y_l = f(z_l), both
  // (output_size_l x batch). z_l is kept only where the derivative needs it
  // (needs_pre_activation); otherwise y_l is computed in place of z_l in output and
  // pre_activation[l] stays empty: one buffer fewer per layer in the cache.
  std::vector<Matrix> pre_activation;
  std::vector<Matrix> output;
  // backward()'s two alternating buffers, each (widest layer output x batch) and viewed through
  // Maps of a layer's shape: one holds dL/dy_l from the layer above and becomes delta_l = dL/dz_l
  // in place, the other receives dL/dy_{l-1} = W_l^T delta_l; then they swap.
  std::array<Matrix, 2> backward_buffer;
  // One layer's weight gradient of one column block after the first (backward()'s
  // parameter_gradient_blocks), sized for the largest layer on first use.
  Matrix gradient_block;
  // A layer's W^T (input_size x output_size), for the dense kernel's input gradient (its left
  // operand must be contiguous along the rows of the result); sized for the largest layer.
  Eigen::Matrix<T, Eigen::Dynamic, 1> transposed_weights;
  Eigen::Index batch = 0;

  // Sizes every buffer for `network` at `batch` columns (no-op when already so sized).
  void prepare(const Mlp<T>& network, Eigen::Index batch_size);
};

template <typename T>
class Mlp {
 public:
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using MatrixMap = Eigen::Map<Matrix>;
  using ConstMatrixMap = Eigen::Map<const Matrix>;
  using VectorMap = Eigen::Map<Vector>;
  using ConstVectorMap = Eigen::Map<const Vector>;

  struct Layer {
    int input_size = 0;
    int output_size = 0;
    Activation activation = Activation::kTanh;
    // W starts at `offset` in parameters(), b at offset + input_size * output_size.
    Eigen::Index offset = 0;
  };

  Mlp() = default;
  // Layers in order, input first; throws std::invalid_argument on a size below 1. Parameters are
  // zero until initialize().
  Mlp(int input_size, const std::vector<LayerSpec>& layers);

  int input_size() const { return input_size_; }
  int output_size() const { return layers_.empty() ? input_size_ : layers_.back().output_size; }
  int layer_count() const { return static_cast<int>(layers_.size()); }
  const Layer& layer(int l) const { return layers_[static_cast<std::size_t>(l)]; }
  const std::vector<Layer>& layers() const { return layers_; }
  // Same layer sizes and activations.
  bool same_architecture(const Mlp& other) const;

  Eigen::Index parameter_count() const { return parameters_.size(); }
  Vector& parameters() { return parameters_; }
  const Vector& parameters() const { return parameters_; }
  // W_l (output_size x input_size) and b_l (output_size) as views into parameters().
  MatrixMap weights(int l);
  ConstMatrixMap weights(int l) const;
  VectorMap biases(int l);
  ConstVectorMap biases(int l) const;

  // Weights and biases of each layer uniform in +-1 / sqrt(fan_in) (FACTS section 4).
  void initialize(Rng& rng);

  // Runs the network on `input` (input_size x batch); returns the last layer's output
  // (output_size x batch), which lives in `workspace` until its next use.
  const Matrix& forward(const Eigen::Ref<const Matrix>& input, MlpWorkspace<T>& workspace) const;

  // Backpropagates dL/d(output) (output_size x batch) through the pass forward() left in
  // `workspace` for the same `input`.
  //  - parameter_gradient (nullable): dL/d(parameters), resized to parameter_count(); written,
  //    or added to when `accumulate`.
  //  - input_gradient (nullable): dL/d(input) rows [input_gradient_first_row, input_size),
  //    resized to (input_size - first_row) x batch (the critic's action rows for dQ/da).
  //  - parameter_gradient_blocks: column counts summing to the batch; the parameter gradient is
  //    summed one block of columns after the other, each block's sum added to the sum of those
  //    before it. The same bits as data-parallel shares of these sizes, each computed on its
  //    own and then added in order, so one thread can run a whole minibatch (wider, faster
  //    products) and still match a split update. Empty: one block.
  void backward(const Eigen::Ref<const Matrix>& input, MlpWorkspace<T>& workspace,
                const Eigen::Ref<const Matrix>& output_gradient, Vector* parameter_gradient, bool accumulate,
                Matrix* input_gradient, int input_gradient_first_row = 0,
                std::span<const Eigen::Index> parameter_gradient_blocks = {}) const;

 private:
  int input_size_ = 0;
  std::vector<Layer> layers_;
  Vector parameters_;
};

// A network's deterministic forward pass as a callable on (input_size x N) matrices, with its
// own workspace: the shape of l2f::BatchPolicy (common/include/l2f/evaluation.hpp), used for the
// actor in evaluation. Holds a copy of the network, so later training does not change it.
class MlpFunction {
 public:
  explicit MlpFunction(Mlp<float> network);
  void operator()(const Eigen::MatrixXf& inputs, Eigen::MatrixXf& outputs);
  const Mlp<float>& network() const { return network_; }

 private:
  Mlp<float> network_;
  MlpWorkspace<float> workspace_;
};

extern template class Mlp<float>;
extern template class Mlp<double>;
extern template struct MlpWorkspace<float>;
extern template struct MlpWorkspace<double>;

}  // namespace l2f::nn
