#include "drape/render/sh_rotation.hpp"

#include <Eigen/QR>
#include <array>
#include <cmath>

#include "drape/error.hpp"
#include "sh.hpp"

namespace drape {
namespace {

// Degree L's block by sampling: the rotated colour's values at 2 (2L + 1) fixed directions
// d_i are the original's at R^T d_i; the least-squares fit of degree-L harmonics to them is
// exact (rotation keeps each degree's span), D_L = pinv(Y_L(d)) Y_L(R^T d).
template <int L>
struct Block {
  static constexpr int kSize = 2 * L + 1, kSamples = 2 * kSize;
  using Matrix = Eigen::Matrix<double, kSize, kSize>;
  std::array<Eigen::Vector3d, kSamples> directions;
  Eigen::Matrix<double, kSize, kSamples> fit;

  static void basis(const Eigen::Vector3d& d, double* out) {
    double all[16];
    splat::sh_basis(L, d.data(), all);
    for (int k = 0; k < kSize; ++k) out[k] = all[L * L + k];
  }

  Block() {
    Eigen::Matrix<double, kSamples, kSize> y;
    for (int i = 0; i < kSamples; ++i) {  // a Fibonacci sphere: well spread, so the fit is well conditioned
      const double z = 1 - (2.0 * i + 1) / kSamples, r = std::sqrt(1 - z * z), phi = 2.399963229728653 * i;
      directions[std::size_t(i)] = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
      Eigen::Matrix<double, 1, kSize> row;
      basis(directions[std::size_t(i)], row.data());
      y.row(i) = row;
    }
    fit = y.completeOrthogonalDecomposition().pseudoInverse();
  }

  Matrix of(const Eigen::Matrix3d& R) const {
    Eigen::Matrix<double, kSamples, kSize> turned;
    for (int i = 0; i < kSamples; ++i) {
      Eigen::Matrix<double, 1, kSize> row;
      basis(R.transpose() * directions[std::size_t(i)], row.data());
      turned.row(i) = row;
    }
    return fit * turned;
  }
};

template <int L>
const Block<L>& block() {
  static const Block<L> b;
  return b;
}

template <int L>
void rotate_degree(const Eigen::Matrix3d& R, float* rows) {
  constexpr int n = Block<L>::kSize;
  Eigen::Map<Eigen::Matrix<float, n, 3, Eigen::RowMajor>> c(rows + 3 * (L * L - 1));
  c = (block<L>().of(R) * c.template cast<double>()).template cast<float>();
}

void check_degree(int degree) {
  if (degree < 0 || degree > 3) throw Error("SH rotation: degree must be 0..3, got " + std::to_string(degree));
}

}  // namespace

Eigen::MatrixXd sh_rotation(int degree, const Eigen::Matrix3d& R) {
  check_degree(degree);
  const int size = (degree + 1) * (degree + 1) - 1;
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(size, size);
  if (degree >= 1) d.block<3, 3>(0, 0) = block<1>().of(R);
  if (degree >= 2) d.block<5, 5>(3, 3) = block<2>().of(R);
  if (degree >= 3) d.block<7, 7>(8, 8) = block<3>().of(R);
  return d;
}

void rotate_sh(int degree, const Eigen::Matrix3d& R, float* rows) {
  check_degree(degree);
  if (degree >= 1) rotate_degree<1>(R, rows);
  if (degree >= 2) rotate_degree<2>(R, rows);
  if (degree >= 3) rotate_degree<3>(R, rows);
}

}  // namespace drape
