#include "core/normalizer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/testing/gradient_check.h"

namespace tailsafe::core {
namespace {

TEST(RunningMeanStd, MergedBatchesEqualTheWholeSampleStatistics) {
  Matrix<double> all(3, 1000);
  testing::FillNormal(all, 1);
  all.row(1) = all.row(1) * 5.0 + RowVector<double>::Constant(1000, 100.0);
  RunningMeanStd rms(3);
  // Uneven batch sizes.
  int start = 0;
  for (int size : {1, 7, 92, 400, 500}) {
    rms.Update(Eigen::Ref<const Matrix<double>>(all.middleCols(start, size)));
    start += size;
  }
  const Vector<double> mean = all.rowwise().mean();
  const Vector<double> var = (all.colwise() - mean).array().square().rowwise().mean();
  EXPECT_LT((rms.mean() - mean).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((rms.var() - var).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(rms.count(), 1000);
}

TEST(ObsNormalizer, StandardisesAndClips) {
  ObsNormalizer norm(2, {1e-8, 3.0});
  Matrix<float> x(2, 4);
  x << 1, 2, 3, 4,  //
      10, 10, 10, 1000;
  Matrix<float> y = x;
  norm.Normalize(y, true);
  EXPECT_NEAR(y.row(0).mean(), 0.0f, 1e-5);
  EXPECT_NEAR(y(0, 3), 1.5f / std::sqrt(1.25f), 1e-4);
  EXPECT_LE(y.cwiseAbs().maxCoeff(), 3.0f);
  // Frozen statistics: the same input normalises the same way.
  Matrix<float> z = x;
  norm.Normalize(z, false);
  EXPECT_TRUE(z.isApprox(y));
  EXPECT_EQ(norm.stats().count(), 4);
}

TEST(ReturnScaler, DividesByTheStdOfTheDiscountedReturn) {
  ReturnScaler scaler(1, 0.5);
  const unsigned char not_done = 0;
  RowVector<float> r(1);
  // Returns: 1, 1.5, 1.75: their population variance.
  std::vector<double> returns;
  double running = 0;
  for (int t = 0; t < 3; ++t) {
    r(0) = 1.0f;
    running = 0.5 * running + 1.0;
    returns.push_back(running);
    scaler.Scale(r, &not_done, true);
  }
  double m = 0, v = 0;
  for (double x : returns) m += x / 3;
  for (double x : returns) v += (x - m) * (x - m) / 3;
  EXPECT_NEAR(r(0), 1.0 / std::sqrt(v + 1e-8), 1e-3);
}

}  // namespace
}  // namespace tailsafe::core
