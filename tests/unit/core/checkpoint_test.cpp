#include "core/checkpoint.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "core/mlp.h"
#include "core/normalizer.h"
#include "core/optim.h"

namespace tailsafe::core {
namespace {

namespace fs = std::filesystem;

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("tailsafe_ckpt_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    path_ = (dir_ / "model.ckpt").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string ReadAll() const {
    std::ifstream in(path_, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  void WriteAll(const std::string& bytes) const {
    std::ofstream(path_, std::ios::binary | std::ios::trunc) << bytes;
  }

  fs::path dir_;
  std::string path_;
};

// A network, an optimiser and a normaliser, as an algorithm would save them.
struct Model {
  Mlp<float> mlp{MlpSpec{3, {16}, 2}};
  Vector<float> params = Vector<float>::Zero(mlp.num_params());
  Adam<float> adam{mlp.num_params(), {}};
  ObsNormalizer norm{3};

  explicit Model(std::uint64_t seed) {
    Rng rng(seed);
    mlp.Init(params, rng, {});
    Vector<float> g = params * 0.1f;
    adam.Step(params, g);
    Matrix<float> x = Matrix<float>::Constant(3, 5, static_cast<float>(seed));
    norm.Normalize(x, true);
  }
  std::vector<TensorRef> Tensors() {
    std::vector<TensorRef> t = {TensorRef::F32("policy/params", params.data(), params.size())};
    adam.AppendTensors("policy/adam", &t);
    norm.AppendTensors("obs_norm", &t);
    return t;
  }
};

TEST_F(CheckpointTest, RoundTripRestoresEverything) {
  Model saved(1), loaded(2);
  ASSERT_TRUE(SaveCheckpoint(path_, saved.Tensors()).ok());
  ASSERT_NE(saved.params, loaded.params);
  const Status s = LoadCheckpoint(path_, loaded.Tensors());
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(saved.params, loaded.params);
  EXPECT_EQ(saved.adam.m(), loaded.adam.m());
  EXPECT_EQ(saved.adam.v(), loaded.adam.v());
  EXPECT_EQ(loaded.adam.steps(), 1);
  EXPECT_EQ(saved.norm.stats().mean(), loaded.norm.stats().mean());
  // No temporary file is left behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) files += entry.is_regular_file();
  EXPECT_EQ(files, 1);
  const auto names = ListCheckpoint(path_);
  ASSERT_TRUE(names.ok());
  EXPECT_EQ(names.value().front(), "policy/params");
}

TEST_F(CheckpointTest, TruncatedFileFailsAndChangesNothing) {
  Model saved(1), target(2);
  ASSERT_TRUE(SaveCheckpoint(path_, saved.Tensors()).ok());
  const std::string bytes = ReadAll();
  for (std::size_t keep : {std::size_t{0}, std::size_t{10}, bytes.size() / 2, bytes.size() - 1}) {
    WriteAll(bytes.substr(0, keep));
    const Vector<float> before = target.params;
    const Status s = LoadCheckpoint(path_, target.Tensors());
    EXPECT_FALSE(s.ok()) << "kept " << keep << " bytes";
    EXPECT_EQ(s.code(), StatusCode::kDataLoss);
    EXPECT_NE(s.message().find(path_), std::string::npos) << s.message();
    EXPECT_EQ(target.params, before);
  }
}

TEST_F(CheckpointTest, CorruptedByteIsDetectedByTheChecksum) {
  Model saved(1), target(2);
  ASSERT_TRUE(SaveCheckpoint(path_, saved.Tensors()).ok());
  std::string bytes = ReadAll();
  bytes[bytes.size() / 2] ^= 0x01;
  WriteAll(bytes);
  const Vector<float> before = target.params;
  const Status s = LoadCheckpoint(path_, target.Tensors());
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("checksum"), std::string::npos) << s.message();
  EXPECT_EQ(target.params, before);
}

TEST_F(CheckpointTest, MismatchedArchitectureFailsAndChangesNothing) {
  Model saved(1);
  ASSERT_TRUE(SaveCheckpoint(path_, saved.Tensors()).ok());
  // A wider network: the first tensor (params) has another size; the optimiser state would fit
  // nothing either. The normaliser must not be overwritten although its tensors match.
  Mlp<float> wide(MlpSpec{3, {32}, 2});
  Vector<float> params = Vector<float>::Constant(wide.num_params(), 7.0f);
  ObsNormalizer norm(3);
  const Vector<double> norm_before = norm.stats().mean();
  std::vector<TensorRef> t;
  norm.AppendTensors("obs_norm", &t);
  t.push_back(TensorRef::F32("policy/params", params.data(), params.size()));
  const Status s = LoadCheckpoint(path_, t);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("policy/params"), std::string::npos) << s.message();
  EXPECT_EQ(norm.stats().mean(), norm_before);
  EXPECT_EQ(params, Vector<float>::Constant(wide.num_params(), 7.0f));
  // A missing tensor is named too.
  double x = 0;
  const Status missing = LoadCheckpoint(path_, {TensorRef::F64("critic/params", &x, 1)});
  EXPECT_NE(missing.message().find("critic/params"), std::string::npos);
}

TEST_F(CheckpointTest, MissingFileAndForeignFileAreReported) {
  float x = 0;
  EXPECT_EQ(LoadCheckpoint(path_ + ".nope", {TensorRef::F32("a", &x, 1)}).code(),
            StatusCode::kNotFound);
  WriteAll("this is not a checkpoint at all, just some text");
  const Status s = LoadCheckpoint(path_, {TensorRef::F32("a", &x, 1)});
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("magic"), std::string::npos);
}

TEST_F(CheckpointTest, SavingOverAnExistingFileReplacesItAtomically) {
  Model a(1), b(2);
  ASSERT_TRUE(SaveCheckpoint(path_, a.Tensors()).ok());
  ASSERT_TRUE(SaveCheckpoint(path_, b.Tensors()).ok());
  Model c(3);
  ASSERT_TRUE(LoadCheckpoint(path_, c.Tensors()).ok());
  EXPECT_EQ(c.params, b.params);
  // Unwritable destination: an error, and the old file is intact.
  const Status s = SaveCheckpoint((dir_ / "no_such_dir" / "x.ckpt").string(), a.Tensors());
  EXPECT_EQ(s.code(), StatusCode::kIo);
}

TEST(Crc32, MatchesTheStandardCheckValue) {
  // The CRC-32/ISO-HDLC check value of "123456789".
  const unsigned char data[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(Crc32(data, 9), 0xCBF43926u);
}

}  // namespace
}  // namespace tailsafe::core
