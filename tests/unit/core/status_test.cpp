#include "core/status.h"

#include <gtest/gtest.h>

namespace tailsafe::core {
namespace {

Result<int> ParsePositive(int x) {
  if (x <= 0) return InvalidArgument("x must be positive, got " + std::to_string(x));
  return x;
}

TEST(Status, CarriesCodeAndMessage) {
  EXPECT_TRUE(Status::Ok().ok());
  const Status s = DataLoss("file.ckpt is truncated");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.ToString(), "data loss: file.ckpt is truncated");
}

TEST(Result, HoldsAValueOrAnError) {
  EXPECT_EQ(ParsePositive(3).value(), 3);
  const auto bad = ParsePositive(-1);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("-1"), std::string::npos);
}

TEST(CheckDeathTest, AbortsWithThePrefixedMessage) {
  EXPECT_DEATH({ TS_CHECK(1 + 1 == 3) << "arithmetic"; }, "tailsafe: CHECK failed.*arithmetic");
  EXPECT_DEATH((void)ParsePositive(-1).value(), "x must be positive");
}

}  // namespace
}  // namespace tailsafe::core
