// Dense-layer forward and backward passes (common/include/l2f/nn/mlp.hpp).
#include "l2f/nn/mlp.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

#include "l2f/nn/dense_kernel.hpp"

namespace l2f::nn {
namespace {

// The dense kernel serves float networks on AVX-512 builds.
template <typename T>
constexpr bool kDenseKernelServes = std::is_same_v<T, float> && dense::kAvailable;

// Floats per packet of Eigen's vectorized coefficient-wise functions (16 on the kernel's builds).
constexpr Eigen::Index kPacketFloats = Eigen::internal::packet_traits<float>::size;

// Whether a product with `rows` rows of the result goes through the dense kernel (narrow results
// stay with Eigen).
template <typename T>
constexpr bool use_dense_kernel(Eigen::Index rows) {
  return kDenseKernelServes<T> && rows >= dense::kMinimumRows;
}

// dense::multiply for the float networks; use_dense_kernel<T> is false wherever it is not.
template <typename T>
void dense_multiply(int m, int n, int k, const T* a, std::ptrdiff_t lda, const T* b, std::ptrdiff_t b_row_stride,
                    std::ptrdiff_t b_column_stride, const T* bias, T* c, std::ptrdiff_t ldc,
                    dense::Epilogue epilogue = dense::Epilogue::kNone) {
  if constexpr (kDenseKernelServes<T>)
    dense::multiply(m, n, k, a, lda, b, b_row_stride, b_column_stride, bias, c, ldc, epilogue);
  else
    throw std::logic_error("Mlp: the dense kernel serves float networks on AVX-512 builds only");
}

// out (rows x batch, leading dimension rows) = W.rightCols(rows)^T delta for W (outputs x
// inputs) and delta (outputs x batch): the kernel's product with W's last `rows` columns
// transposed into `scratch` first.
template <typename T>
void transposed_weights_times(const Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>>& weights,
                              Eigen::Index rows, const T* delta, Eigen::Index batch,
                              Eigen::Matrix<T, Eigen::Dynamic, 1>& scratch, T* out) {
  if constexpr (kDenseKernelServes<T>) {
    if (batch == 0) return;
    const Eigen::Index outputs = weights.rows();
    Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>> transposed(scratch.data(), rows, outputs);
    transposed = weights.rightCols(rows).transpose();
    dense::multiply(static_cast<int>(rows), static_cast<int>(batch), static_cast<int>(outputs), transposed.data(),
                    rows, delta, 1, outputs, nullptr, out, rows);
  } else {
    throw std::logic_error("Mlp: the dense kernel serves float networks on AVX-512 builds only");
  }
}

}  // namespace

template <typename T>
void MlpWorkspace<T>::prepare(const Mlp<T>& network, Eigen::Index batch_size) {
  const auto layers = static_cast<std::size_t>(network.layer_count());
  if (pre_activation.size() != layers) {
    pre_activation.resize(layers);
    output.resize(layers);
  }
  // dL/dy of every layer but the input: each layer's input above the first is the output below.
  int widest = 0;
  for (std::size_t l = 0; l < layers; ++l) {
    const auto& layer = network.layer(static_cast<int>(l));
    if (needs_pre_activation(layer.activation))
      pre_activation[l].resize(layer.output_size, batch_size);
    else
      pre_activation[l].resize(0, 0);
    output[l].resize(layer.output_size, batch_size);
    widest = std::max(widest, layer.output_size);
  }
  for (auto& buffer : backward_buffer) buffer.resize(widest, batch_size);
  Eigen::Index largest = 0;
  for (const auto& layer : network.layers())
    largest = std::max(largest, Eigen::Index(layer.input_size) * layer.output_size);
  if (transposed_weights.size() < largest) transposed_weights.resize(largest);
  batch = batch_size;
}

template <typename T>
Mlp<T>::Mlp(int input_size, const std::vector<LayerSpec>& layers) : input_size_(input_size) {
  if (input_size < 1) throw std::invalid_argument("Mlp: input size " + std::to_string(input_size) + " < 1");
  if (layers.empty()) throw std::invalid_argument("Mlp: no layers");
  Eigen::Index offset = 0;
  int in = input_size;
  for (const auto& spec : layers) {
    if (spec.output_size < 1)
      throw std::invalid_argument("Mlp: layer " + std::to_string(layers_.size()) + " output size " +
                                  std::to_string(spec.output_size) + " < 1");
    layers_.push_back(Layer{in, spec.output_size, spec.activation, offset});
    offset += static_cast<Eigen::Index>(in) * spec.output_size + spec.output_size;
    in = spec.output_size;
  }
  parameters_ = Vector::Zero(offset);
}

template <typename T>
bool Mlp<T>::same_architecture(const Mlp& other) const {
  if (input_size_ != other.input_size_ || layers_.size() != other.layers_.size()) return false;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const auto &a = layers_[l], &b = other.layers_[l];
    if (a.output_size != b.output_size || a.activation != b.activation) return false;
  }
  return true;
}

template <typename T>
typename Mlp<T>::MatrixMap Mlp<T>::weights(int l) {
  const auto& L = layer(l);
  return MatrixMap(parameters_.data() + L.offset, L.output_size, L.input_size);
}
template <typename T>
typename Mlp<T>::ConstMatrixMap Mlp<T>::weights(int l) const {
  const auto& L = layer(l);
  return ConstMatrixMap(parameters_.data() + L.offset, L.output_size, L.input_size);
}
template <typename T>
typename Mlp<T>::VectorMap Mlp<T>::biases(int l) {
  const auto& L = layer(l);
  return VectorMap(parameters_.data() + L.offset + Eigen::Index(L.input_size) * L.output_size, L.output_size);
}
template <typename T>
typename Mlp<T>::ConstVectorMap Mlp<T>::biases(int l) const {
  const auto& L = layer(l);
  return ConstVectorMap(parameters_.data() + L.offset + Eigen::Index(L.input_size) * L.output_size, L.output_size);
}

template <typename T>
void Mlp<T>::initialize(Rng& rng) {
  for (int l = 0; l < layer_count(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(layer(l).input_size));
    auto W = weights(l);
    // Column-major order over W, then b: fixed, so a seed gives the same network everywhere.
    for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = T(rng.uniform(-bound, bound));
    auto b = biases(l);
    for (Eigen::Index i = 0; i < b.size(); ++i) b[i] = T(rng.uniform(-bound, bound));
  }
}

template <typename T>
const typename Mlp<T>::Matrix& Mlp<T>::forward(const Eigen::Ref<const Matrix>& input, MlpWorkspace<T>& ws) const {
  if (input.rows() != input_size_)
    throw std::invalid_argument("Mlp::forward: input has " + std::to_string(input.rows()) + " rows, expected " +
                                std::to_string(input_size_));
  const Eigen::Index batch = input.cols();
  // Resizing to the shape a buffer already has is free, so this allocates only on a new shape.
  ws.prepare(*this, batch);
  for (int l = 0; l < layer_count(); ++l) {
    const auto li = static_cast<std::size_t>(l);
    const bool keep_z = needs_pre_activation(layers_[li].activation);
    Matrix& z = keep_z ? ws.pre_activation[li] : ws.output[li];
    const auto b = biases(l);
    const auto& L = layers_[li];
    // The kernel applies tanh as it stores y = f(z) where Eigen's pass below would compute it on
    // whole packets only (rows a multiple of 16, so no coefficient takes its scalar tail): the
    // same bits, one pass over the layer's output fewer.
    bool activated = false;
    if (use_dense_kernel<T>(L.output_size) && batch > 0) {
      // z = b + W x, the bias as the start of each coefficient's chain.
      const T* x = l == 0 ? input.data() : ws.output[li - 1].data();
      const Eigen::Index x_stride = l == 0 ? input.outerStride() : Eigen::Index(L.input_size);
      activated = L.activation == Activation::kTanh && L.output_size % kPacketFloats == 0;
      dense_multiply<T>(L.output_size, static_cast<int>(batch), L.input_size, weights(l).data(), L.output_size, x,
                        1, x_stride, b.data(), z.data(), L.output_size,
                        activated ? dense::Epilogue::kTanh : dense::Epilogue::kNone);
    } else {
      // Broadcasting b first and accumulating the product saves Eigen's zeroing pass over z (a
      // column loop: Eigen's replicate() evaluates an integer division per coefficient).
      for (Eigen::Index c = 0; c < batch; ++c) z.col(c) = b;
      if (l == 0)
        z.noalias() += weights(l) * input;
      else
        z.noalias() += weights(l) * ws.output[li - 1];
    }
    // Without a kept z, y = f(z) overwrites z in output (identity: z is y already).
    auto y = ws.output[li].array();
    if (!activated && (keep_z || layers_[li].activation != Activation::kIdentity))
      apply_activation<T>(layers_[li].activation, z.array(), y);
  }
  return ws.output.back();
}

template <typename T>
void Mlp<T>::backward(const Eigen::Ref<const Matrix>& input, MlpWorkspace<T>& ws,
                      const Eigen::Ref<const Matrix>& output_gradient, Vector* parameter_gradient, bool accumulate,
                      Matrix* input_gradient, int input_gradient_first_row,
                      std::span<const Eigen::Index> parameter_gradient_blocks) const {
  const Eigen::Index batch = input.cols();
  if (ws.batch != batch || ws.output.size() != layers_.size())
    throw std::logic_error("Mlp::backward: workspace does not hold a forward pass of this batch");
  if (output_gradient.rows() != output_size() || output_gradient.cols() != batch)
    throw std::invalid_argument("Mlp::backward: output gradient is " + std::to_string(output_gradient.rows()) + " x " +
                                std::to_string(output_gradient.cols()) + ", expected " +
                                std::to_string(output_size()) + " x " + std::to_string(batch));
  if (input_gradient_first_row < 0 || input_gradient_first_row >= input_size_)
    throw std::invalid_argument("Mlp::backward: input gradient first row out of range");
  const Eigen::Index whole[] = {batch};
  const std::span<const Eigen::Index> blocks = parameter_gradient_blocks.empty() ? whole : parameter_gradient_blocks;
  Eigen::Index block_columns = 0;
  for (const Eigen::Index columns : blocks) {
    if (columns < 1)
      throw std::invalid_argument("Mlp::backward: a gradient block of " + std::to_string(columns) + " columns");
    block_columns += columns;
  }
  if (block_columns != batch)
    throw std::invalid_argument("Mlp::backward: gradient blocks of " + std::to_string(block_columns) +
                                " columns for a batch of " + std::to_string(batch));
  if (parameter_gradient != nullptr) {
    if (!accumulate)
      parameter_gradient->resize(parameters_.size());
    else if (parameter_gradient->size() == 0)
      parameter_gradient->setZero(parameters_.size());
    else if (parameter_gradient->size() != parameters_.size())
      throw std::invalid_argument("Mlp::backward: accumulated gradient has the wrong size");
  }
  // Buffer `current` holds dL/dy of the layer being differentiated (below the last layer).
  std::size_t current = 0;
  for (int l = layer_count() - 1; l >= 0; --l) {
    const auto li = static_cast<std::size_t>(l);
    const auto& L = layers_[li];
    // delta_l = dL/dy_l * f'(z_l); dL/dy_l is the output gradient for the last layer, else what
    // the layer above propagated into the same buffer (overwritten coefficient by coefficient).
    Eigen::Map<Matrix> delta(ws.backward_buffer[current].data(), L.output_size, batch);
    auto d = delta.array();
    // Where z is not kept the derivative reads y alone, and y stands in for z.
    const Matrix& z = needs_pre_activation(L.activation) ? ws.pre_activation[li] : ws.output[li];
    if (l == layer_count() - 1)
      activation_backward<T>(L.activation, z.array(), ws.output[li].array(), output_gradient.array(), d);
    else
      activation_backward<T>(L.activation, z.array(), ws.output[li].array(), delta.array(), d);
    if (parameter_gradient != nullptr) {
      MatrixMap dW(parameter_gradient->data() + L.offset, L.output_size, L.input_size);
      VectorMap db(parameter_gradient->data() + L.offset + Eigen::Index(L.input_size) * L.output_size,
                   L.output_size);
      const Eigen::Ref<const Matrix> layer_input = l == 0 ? input : Eigen::Ref<const Matrix>(ws.output[li - 1]);
      Eigen::Index first = 0;
      for (const Eigen::Index columns : blocks) {
        const auto d = delta.middleCols(first, columns);
        if (use_dense_kernel<T>(L.output_size)) {
          // dW (out x in) = d X^T over the block's columns: X's columns are the kernel's rows of B.
          const bool add = accumulate || first > 0;
          if (add && ws.gradient_block.size() < dW.size()) ws.gradient_block.resize(dW.size(), 1);
          T* product = add ? ws.gradient_block.data() : dW.data();
          dense_multiply<T>(L.output_size, L.input_size, static_cast<int>(columns), d.data(), L.output_size,
                            layer_input.data() + first * layer_input.outerStride(), layer_input.outerStride(), 1,
                            nullptr, product, L.output_size);
          if (add) dW += MatrixMap(product, L.output_size, L.input_size);
        } else if (first == 0) {
          if (accumulate)
            dW.noalias() += d * layer_input.middleCols(first, columns).transpose();
          else
            dW.noalias() = d * layer_input.middleCols(first, columns).transpose();
        } else {
          // The block's own product, then one addition: "+=" straight into dW would let Eigen's
          // matrix-vector path (a one-row layer) add partial sums, other bits than a share's.
          if (ws.gradient_block.size() < dW.size()) ws.gradient_block.resize(dW.size(), 1);
          MatrixMap block(ws.gradient_block.data(), L.output_size, L.input_size);
          block.noalias() = d * layer_input.middleCols(first, columns).transpose();
          dW += block;
        }
        if (accumulate || first > 0)
          db.noalias() += d.rowwise().sum();
        else
          db.noalias() = d.rowwise().sum();
        first += columns;
      }
    }
    if (l > 0) {
      Eigen::Map<Matrix> dy_below(ws.backward_buffer[1 - current].data(), L.input_size, batch);
      if (use_dense_kernel<T>(L.input_size))
        transposed_weights_times<T>(weights(l), L.input_size, delta.data(), batch, ws.transposed_weights,
                                    dy_below.data());
      else
        dy_below.noalias() = weights(l).transpose() * delta;
      current = 1 - current;
    } else if (input_gradient != nullptr) {
      const int rows = input_size_ - input_gradient_first_row;
      input_gradient->resize(rows, batch);
      if (use_dense_kernel<T>(rows))
        transposed_weights_times<T>(weights(0), rows, delta.data(), batch, ws.transposed_weights,
                                    input_gradient->data());
      else
        input_gradient->noalias() = weights(0).rightCols(rows).transpose() * delta;
    }
  }
}

template class Mlp<float>;
template class Mlp<double>;
template struct MlpWorkspace<float>;
template struct MlpWorkspace<double>;

MlpFunction::MlpFunction(Mlp<float> network) : network_(std::move(network)) {}

void MlpFunction::operator()(const Eigen::MatrixXf& inputs, Eigen::MatrixXf& outputs) {
  outputs = network_.forward(inputs, workspace_);
}

}  // namespace l2f::nn
