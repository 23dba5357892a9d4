#pragma once
// Turning spherical-harmonic colour (3DGS's real basis, order and signs, as the renderer reads
// it) with the Gaussian it belongs to: a colour f(d) of the view direction d becomes
// f'(d) = f(R^T d) when its Gaussian is rotated by R. Each degree's coefficients mix only among
// themselves, so the matrix is block-diagonal; degree 0 (the base colour) does not change.
#include <Eigen/Core>

namespace drape {

// ((degree + 1)^2 - 1) square: c' = D c for the coefficient rows of degrees 1..degree (0..3).
Eigen::MatrixXd sh_rotation(int degree, const Eigen::Matrix3d& R);

// In place: `rows` holds (degree + 1)^2 - 1 rows of RGB (row-major), degree 1 first.
void rotate_sh(int degree, const Eigen::Matrix3d& R, float* rows);

}  // namespace drape
