// Matrices of coefficients uniform in [-scale, scale], drawn in column-major order from an
// l2f::Rng: the inputs and output gradients of the network tests.
#pragma once

#include <Eigen/Core>

#include "l2f/rng.hpp"

namespace l2f::test {

inline Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng, double scale = 1.0) {
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = scale * rng.uniform(-1, 1);
  return m;
}

}  // namespace l2f::test
