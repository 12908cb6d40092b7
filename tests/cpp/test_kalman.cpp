// The fixed-size Kalman filter on its own, against closed forms and batch least squares.
#include "catch.hpp"
#include <Eigen/Dense>
#include <random>

#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/estimation/kalman.hpp"

using namespace bevstruct;

template class bevstruct::KalmanFilter<double, 1, 1>;
template class bevstruct::KalmanFilter<double, 2, 2>;
template class bevstruct::KalmanFilter<double, 4, 4>;
template class bevstruct::KalmanFilter<float, 3, 2>;

TEMPLATE_TEST_CASE("a constant is estimated with the closed-form variance 1/(1/P0 + n/R)", "[kalman]", float, double) {
  using T = TestType;
  using KF = KalmanFilter<T, 1, 1>;
  std::mt19937 rng(1);
  std::normal_distribution<T> noise(T(0), T(0.5));
  const T truth = T(3), P0 = T(4), R = T(0.25);
  KF kf(typename KF::State(T(0)), typename KF::StateCov(P0));
  T prev = P0;
  for (int n = 1; n <= 200; ++n) {
    kf.update(typename KF::Measurement(truth + noise(rng)), typename KF::MeasurementMatrix(T(1)),
              typename KF::MeasurementCov(R));
    const T expected = T(1) / (T(1) / P0 + T(n) / R);
    REQUIRE(kf.covariance()(0, 0) == Approx(expected).epsilon(1e-3));
    REQUIRE(kf.covariance()(0, 0) < prev);  // the variance falls with every observation
    prev = kf.covariance()(0, 0);
  }
  CHECK(kf.state()(0) == Approx(truth).margin(0.15));
}

TEST_CASE("the filter equals batch weighted least squares for a static linear model", "[kalman]") {
  // x ∈ R⁴ observed through random 2×4 H with noise R; KF after n updates =
  // (P0⁻¹ + Σ HᵀR⁻¹H)⁻¹ (P0⁻¹x0 + Σ HᵀR⁻¹z).
  using KF = KalmanFilter<double, 4, 2>;
  std::mt19937 rng(4);
  std::normal_distribution<double> N(0.0, 1.0);
  KF::State x0 = KF::State::Zero();
  KF::StateCov P0 = KF::StateCov::Identity() * 10.0;
  KF kf(x0, P0);
  Eigen::Matrix4d info = P0.inverse();
  Eigen::Vector4d b = info * x0;
  for (int k = 0; k < 30; ++k) {
    KF::MeasurementMatrix H;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 4; ++j) H(i, j) = N(rng);
    KF::MeasurementCov R;
    R << 0.5, 0.1, 0.1, 0.3;
    KF::Measurement z(N(rng), N(rng));
    kf.update(z, H, R);
    info += H.transpose() * R.inverse() * H;
    b += H.transpose() * R.inverse() * z;
  }
  const Eigen::Matrix4d P = info.inverse();
  const Eigen::Vector4d x = P * b;
  CHECK((kf.state() - x).norm() < 1e-9);
  CHECK((kf.covariance() - P).norm() < 1e-9);
  CHECK((kf.covariance() - kf.covariance().transpose()).norm() == 0.0);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(kf.covariance());
  CHECK(es.eigenvalues().minCoeff() > 0);
}

TEST_CASE("a wrapped angle innovation estimates an angle across the ±pi seam", "[kalman]") {
  // Measurements scatter around π, on both sides of the seam (some near −π).
  using KF = KalmanFilter2d;
  std::mt19937 rng(8);
  std::normal_distribution<double> N(0.0, 0.05);
  KF wrapped(KF::State(1.0, 3.1), KF::StateCov::Identity()), naive = wrapped;
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector2d z(1.0 + N(rng), wrap_to_pi(kPi<double> + N(rng)));
    const Eigen::Matrix2d R = Eigen::Vector2d(0.01, 0.0025).asDiagonal();
    Eigen::Vector2d y = z - wrapped.state();
    y(1) = angle_diff(z(1), wrapped.state()(1));
    wrapped.update_innovation(y, Eigen::Matrix2d::Identity(), R);
    wrapped.state()(1) = wrap_to_pi(wrapped.state()(1));
    naive.update(z, Eigen::Matrix2d::Identity(), R);
  }
  CHECK(std::abs(angle_diff(wrapped.state()(1), kPi<double>)) < 0.02);
  CHECK(std::abs(angle_diff(naive.state()(1), kPi<double>)) > 0.5);  // why the wrap is needed
}

TEST_CASE("predict adds process noise and a linear model", "[kalman]") {
  using KF = KalmanFilter<double, 2, 1>;
  KF kf(KF::State(1.0, 2.0), KF::StateCov::Identity());
  KF::StateCov F;
  F << 1, 0.1, 0, 1;  // constant velocity, dt = 0.1
  kf.predict(F, KF::StateCov::Identity() * 0.01);
  CHECK(kf.state()(0) == Approx(1.2));
  CHECK(kf.covariance()(0, 0) == Approx(1 + 0.01 + 0.01));
  kf.predict(KF::StateCov::Identity());
  CHECK(kf.covariance()(1, 1) == Approx(2.01));
}

TEST_CASE("the Kalman filter rejects non-finite starts and a non-positive innovation covariance", "[kalman][errors]") {
  using KF = KalmanFilter2d;
  KF kf;
  CHECK_THROWS_AS(kf.reset(KF::State(std::nan(""), 0), KF::StateCov::Identity()), Error);
  CHECK_THROWS_AS(kf.reset(KF::State(0, 0), KF::StateCov::Constant(INFINITY)), Error);
  CHECK_THROWS_WITH(kf.update(KF::Measurement(0, 0), KF::MeasurementMatrix::Identity(), -10 * KF::MeasurementCov::Identity()),
                    bvt::Contains("positive definite"));
}
