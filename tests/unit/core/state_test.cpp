#include "core/state.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <deque>
#include <limits>
#include <vector>

#include "core/optim.h"
#include "core/rng.h"

namespace tailsafe::core {
namespace {

struct Everything {
  double d = 0;
  float f = 0;
  int i = 0;
  std::int64_t l = 0;
  bool b = false;
  std::vector<double> v;
  std::deque<int> q;
  Vector<float> vec;
  Matrix<double> mat;
  template <typename Archive>
  void State(Archive& a) {
    a(d, f, i, l, b, v, q, vec, mat);
  }
};

// Values survive bit for bit, whatever they are: NaN payloads, signed zeros, infinities.
TEST(State, RoundTripKeepsEveryBit) {
  Everything x;
  x.d = std::bit_cast<double>(std::uint64_t{0x7ff8dead0000beefULL});  // a NaN with a payload
  x.f = -0.0f;
  x.i = -7;
  x.l = std::numeric_limits<std::int64_t>::min();
  x.b = true;
  x.v = {1.5, -std::numeric_limits<double>::infinity(), 3e-310};
  x.q = {4, 5};
  x.vec = Vector<float>::LinSpaced(5, -1, 1);
  x.mat = Matrix<double>::Random(3, 2);
  StateWriter w;
  w(x);
  Everything y;
  y.vec = Vector<float>::Zero(5);  // fixed architecture: the size must match
  StateReader r(w.words());
  r(y);
  ASSERT_TRUE(r.Finish().ok()) << r.status().ToString();
  EXPECT_EQ(std::bit_cast<std::uint64_t>(y.d), std::bit_cast<std::uint64_t>(x.d));
  EXPECT_TRUE(std::signbit(y.f));
  EXPECT_EQ(y.i, x.i);
  EXPECT_EQ(y.l, x.l);
  EXPECT_TRUE(y.b);
  ASSERT_EQ(y.v.size(), 3u);
  EXPECT_EQ(y.v[1], x.v[1]);
  EXPECT_EQ(y.v[2], x.v[2]);  // a subnormal
  EXPECT_EQ(y.q, x.q);
  EXPECT_EQ(y.vec, x.vec);
  EXPECT_EQ(y.mat, x.mat);  // resized from empty
}

// An RNG and an Adam optimiser restored from a snapshot continue exactly as the originals.
TEST(State, RngAndAdamContinueExactly) {
  Rng a(42);
  a.Normal();  // leaves a cached second normal variate: part of the state
  Adam<float> opt(3, AdamOptions{});
  Vector<float> p = Vector<float>::Ones(3), g = Vector<float>::Constant(3, 0.5f);
  opt.Step(p, g);
  StateWriter w;
  w(a, opt);
  Rng b(7);
  Adam<float> opt2(3, AdamOptions{});
  StateReader r(w.words());
  r(b, opt2);
  ASSERT_TRUE(r.Finish().ok());
  for (int i = 0; i < 5; ++i) EXPECT_EQ(a.Normal(), b.Normal());
  Vector<float> p2 = p;
  opt.Step(p, g);
  opt2.Step(p2, g);
  EXPECT_EQ(p, p2);
  EXPECT_EQ(opt2.steps(), 2);
}

TEST(State, ShortLongAndMismatchedSnapshotsAreErrors) {
  Everything x;
  x.vec = Vector<float>::Zero(4);
  x.v = {1, 2};
  StateWriter w;
  w(x);
  // Too short: every prefix fails, none crashes.
  for (std::size_t n = 0; n < w.words().size(); ++n) {
    const std::vector<std::int64_t> shorter(w.words().begin(), w.words().begin() + n);
    Everything y;
    y.vec = Vector<float>::Zero(4);
    StateReader r(shorter);
    r(y);
    EXPECT_FALSE(r.Finish().ok()) << n;
  }
  // Too long: the reader names the words left over.
  std::vector<std::int64_t> longer = w.words();
  longer.push_back(0);
  Everything y;
  y.vec = Vector<float>::Zero(4);
  StateReader r(longer);
  r(y);
  EXPECT_TRUE(r.status().ok());
  EXPECT_FALSE(r.Finish().ok());
  // Another architecture: a fixed-size vector of 5 against 4 saved.
  Everything z;
  z.vec = Vector<float>::Zero(5);
  StateReader rz(w.words());
  rz(z);
  EXPECT_FALSE(rz.status().ok());
  EXPECT_NE(rz.status().message().find("expected 5"), std::string::npos) << rz.status().message();
  // Matrix sides whose product overflows 64 bits are rejected (the matrix x.mat: its rows and
  // columns are the two words after x.vec's elements).
  std::vector<std::int64_t> wide = w.words();
  const std::size_t mat_at = wide.size() - 2;  // x.mat is empty: rows, cols are the last words
  wide[mat_at] = wide[mat_at + 1] = std::int64_t{1} << 40;
  Everything m;
  m.vec = Vector<float>::Zero(4);
  StateReader rm(wide);
  rm(m);
  EXPECT_FALSE(rm.status().ok());
  // A list length beyond the snapshot's size is rejected before any allocation.
  std::vector<std::int64_t> huge = w.words();
  huge[5] = std::int64_t{1} << 60;  // the length of x.v
  Everything h;
  h.vec = Vector<float>::Zero(4);
  StateReader rh(huge);
  rh(h);
  EXPECT_FALSE(rh.status().ok());
}

}  // namespace
}  // namespace tailsafe::core
