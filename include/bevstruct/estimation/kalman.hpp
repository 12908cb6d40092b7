#pragma once
/// @file A fixed-size linear Kalman filter over Eigen, reusable on its own.
///
/// State x ∈ R^N with covariance P (N×N), measurement z ∈ R^M:
///   predict:  x ← F x,            P ← F P Fᵀ + Q
///   update:   y = z − H x          (or a caller-supplied innovation, e.g. with a wrapped angle)
///             S = H P Hᵀ + R,      K = P Hᵀ S⁻¹
///             x ← x + K y,         P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form)
/// The Joseph form keeps P symmetric positive semi-definite under rounding.
/// Invariant: P is symmetric (re-symmetrised after every step).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>

#include "bevstruct/core/error.hpp"

namespace bevstruct {

/// Linear Kalman filter with an N-dimensional state and M-dimensional measurements.
template <class T, int N, int M>
class KalmanFilter {
 public:
  static_assert(N > 0 && M > 0, "KalmanFilter: dimensions must be positive");
  using Scalar = T;
  using State = Eigen::Matrix<T, N, 1>;
  using StateCov = Eigen::Matrix<T, N, N>;
  using Measurement = Eigen::Matrix<T, M, 1>;
  using MeasurementCov = Eigen::Matrix<T, M, M>;
  using MeasurementMatrix = Eigen::Matrix<T, M, N>;
  using Gain = Eigen::Matrix<T, N, M>;

  /// A filter at x = 0 with P = I.
  KalmanFilter() : x_(State::Zero()), P_(StateCov::Identity()) {}
  /// A filter at `x0` with covariance `P0` (must be finite and symmetric).
  KalmanFilter(const State& x0, const StateCov& P0) { reset(x0, P0); }

  /// Restarts at `x0` with covariance `P0`; throws bevstruct::Error on non-finite input.
  void reset(const State& x0, const StateCov& P0) {
    BEVSTRUCT_CHECK(x0.allFinite(), "KalmanFilter.reset: x0 must be finite");
    BEVSTRUCT_CHECK(P0.allFinite(), "KalmanFilter.reset: P0 must be finite");
    x_ = x0;
    P_ = T(0.5) * (P0 + P0.transpose());
  }

  /// Random-walk prediction x ← x, P ← P + Q.
  void predict(const StateCov& Q) {
    P_ += Q;
    symmetrise();
  }
  /// Linear prediction x ← F x, P ← F P Fᵀ + Q.
  void predict(const StateCov& F, const StateCov& Q) {
    x_ = F * x_;
    P_ = F * P_ * F.transpose() + Q;
    symmetrise();
  }

  /// Update with a measurement z = H x + v, v ~ N(0, R). Returns the squared
  /// Mahalanobis distance yᵀ S⁻¹ y of the innovation (the NIS).
  T update(const Measurement& z, const MeasurementMatrix& H, const MeasurementCov& R) {
    return update_innovation(z - H * x_, H, R);
  }

  /// Update with a caller-computed innovation y (for instance with an angle
  /// component wrapped to (−π, π]). Returns the NIS yᵀ S⁻¹ y.
  /// Throws bevstruct::Error when S is not positive definite.
  T update_innovation(const Measurement& y, const MeasurementMatrix& H, const MeasurementCov& R) {
    const MeasurementCov S = H * P_ * H.transpose() + R;
    const Eigen::LDLT<MeasurementCov> ldlt(S);
    BEVSTRUCT_CHECK(ldlt.info() == Eigen::Success && ldlt.isPositive(),
                    "KalmanFilter.update: innovation covariance is not positive definite");
    const Gain K = ldlt.solve(H * P_.transpose()).transpose();  // P Hᵀ S⁻¹ (S, P symmetric)
    x_ += K * y;
    const StateCov I_KH = StateCov::Identity() - K * H;
    P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();
    symmetrise();
    return y.dot(ldlt.solve(y));
  }

  /// Squared Mahalanobis distance of a would-be innovation y, without updating.
  T mahalanobis2(const Measurement& y, const MeasurementMatrix& H, const MeasurementCov& R) const {
    const MeasurementCov S = H * P_ * H.transpose() + R;
    return y.dot(S.ldlt().solve(y));
  }

  /// Current state estimate.
  const State& state() const { return x_; }
  /// Mutable state, for callers that re-parametrise (e.g. flip a line's normal).
  State& state() { return x_; }
  /// Current state covariance (symmetric).
  const StateCov& covariance() const { return P_; }
  /// Mutable covariance; callers must keep it symmetric PSD.
  StateCov& covariance() { return P_; }

 private:
  void symmetrise() { P_ = T(0.5) * (P_ + P_.transpose()).eval(); }

  State x_;
  StateCov P_;
};

template <class T> using KalmanFilter2 = KalmanFilter<T, 2, 2>;  ///< (ρ, α) wall filter
template <class T> using KalmanFilter4 = KalmanFilter<T, 4, 4>;  ///< joint (ρ, α, d1, d2) wall filter
using KalmanFilter2d = KalmanFilter2<double>;
using KalmanFilter4d = KalmanFilter4<double>;

}  // namespace bevstruct
