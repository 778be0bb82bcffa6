// Activation functions of the dense layers and their derivatives (FACTS.md section 4: tanh
// hidden layers, tanh actor output, linear critic output; FAST_TANH is the reference's rational
// approximation). Coefficient-wise over Eigen arrays so that they vectorize.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace l2f::nn {

// Same numbering as l2f.config.Activation and l2f.policy.LayerActivation.
enum class Activation : std::uint8_t {
  kTanh = 0,
  // x(27 + x^2) / (27 + 9 x^2) on x clamped to [-3, 3]: equals +-1 at +-3 and has a zero
  // derivative there, so it is continuous and monotone (rl-tools fast_tanh).
  kFastTanh = 1,
  kRelu = 2,
  kIdentity = 3,
};

inline const char* activation_name(Activation a) {
  switch (a) {
    case Activation::kTanh: return "tanh";
    case Activation::kFastTanh: return "fast_tanh";
    case Activation::kRelu: return "relu";
    case Activation::kIdentity: return "identity";
  }
  return "unknown";
}

// The activation with this wire number; throws std::invalid_argument for an unknown one.
inline Activation activation_from_index(int index) {
  if (index < 0 || index > 3) throw std::invalid_argument("unknown activation " + std::to_string(index));
  return static_cast<Activation>(index);
}

// Whether f'(z) needs z itself: tanh' = 1 - y^2 and identity' = 1 are functions of y = f(z).
inline bool needs_pre_activation(Activation a) { return a == Activation::kFastTanh || a == Activation::kRelu; }

// y = f(z), coefficient-wise. `y` may be `z` itself.
template <typename T, typename In, typename Out>
inline void apply_activation(Activation a, const Eigen::ArrayBase<In>& z, Eigen::ArrayBase<Out>& y) {
  switch (a) {
    case Activation::kTanh: y = z.tanh(); return;
    case Activation::kFastTanh: {
      // Evaluated in two passes (clamp, then the rational) so that Eigen does not clamp twice.
      y = z.max(T(-3)).min(T(3));
      y = y * (T(27) + y.square()) / (T(27) + T(9) * y.square());
      return;
    }
    case Activation::kRelu: y = z.max(T(0)); return;
    case Activation::kIdentity: y = z; return;
  }
}

// dz = dy * f'(z), coefficient-wise, with y = f(z) available (tanh' = 1 - y^2 needs no z).
template <typename T, typename Z, typename Y, typename DY, typename DZ>
inline void activation_backward(Activation a, const Eigen::ArrayBase<Z>& z, const Eigen::ArrayBase<Y>& y,
                                const Eigen::ArrayBase<DY>& dy, Eigen::ArrayBase<DZ>& dz) {
  switch (a) {
    case Activation::kTanh: dz = dy * (T(1) - y.square()); return;
    case Activation::kFastTanh:
      // d/dx x(27 + x^2) / (27 + 9 x^2) = (9 - x^2)^2 / (9 (3 + x^2)^2), zero outside [-3, 3].
      dz = (z.abs() < T(3)).select(dy * (T(9) - z.square()).square() / (T(9) * (T(3) + z.square()).square()), T(0));
      return;
    case Activation::kRelu: dz = (z > T(0)).select(dy, T(0)); return;
    case Activation::kIdentity: dz = dy; return;
  }
}

}  // namespace l2f::nn
