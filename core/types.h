// Eigen aliases used across tailsafe. Matrices are column-major with one sample per column:
// a batch of observations is (obs_dim x batch).
#ifndef TAILSAFE_CORE_TYPES_H_
#define TAILSAFE_CORE_TYPES_H_

#include <Eigen/Core>

namespace tailsafe::core {

template <typename S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <typename S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <typename S>
using RowVector = Eigen::Matrix<S, 1, Eigen::Dynamic>;

template <typename S>
using MatrixRef = Eigen::Ref<Matrix<S>>;
template <typename S>
using ConstMatrixRef = const Eigen::Ref<const Matrix<S>>&;
template <typename S>
using VectorRef = Eigen::Ref<Vector<S>>;
template <typename S>
using ConstVectorRef = const Eigen::Ref<const Vector<S>>&;
template <typename S>
using RowVectorRef = Eigen::Ref<RowVector<S>>;
template <typename S>
using ConstRowVectorRef = const Eigen::Ref<const RowVector<S>>&;

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_TYPES_H_
