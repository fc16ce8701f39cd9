// Exact snapshots of a component's state for resumable runs: a flat list of 64-bit words.
//
// A component writes its state once, as a member template applied to either archive:
//   template <typename Archive> void State(Archive& a) { a(lambda_, integral_, history_); }
// StateWriter appends the values; StateReader reads them back in the same order into the same
// members. Doubles and floats are stored by their bits (NaN payloads and signed zeros survive),
// integers by value; std::vector and Eigen vectors and matrices as their size followed by the
// elements. A reader that runs out of words or meets a size that differs from a fixed-size
// target (e.g. a network saved with another architecture) records the first problem in
// status() and leaves the remaining targets unchanged.
#ifndef TAILSAFE_CORE_STATE_H_
#define TAILSAFE_CORE_STATE_H_

#include <Eigen/Core>
#include <array>
#include <bit>
#include <cstdint>
#include <deque>
#include <string>
#include <type_traits>
#include <vector>

#include "core/status.h"

namespace tailsafe::core {

class StateWriter {
 public:
  template <typename... T>
  void operator()(const T&... values) {
    (Put(values), ...);
  }
  const std::vector<std::int64_t>& words() const { return words_; }

 private:
  template <typename T>
  void Put(const T& v) {
    if constexpr (std::is_same_v<T, double>) {
      words_.push_back(std::bit_cast<std::int64_t>(v));
    } else if constexpr (std::is_same_v<T, float>) {
      words_.push_back(std::bit_cast<std::int32_t>(v));
    } else if constexpr (std::is_integral_v<T> || std::is_enum_v<T>) {
      words_.push_back(static_cast<std::int64_t>(v));
    } else if constexpr (requires { const_cast<T&>(v).State(*this); }) {
      const_cast<T&>(v).State(*this);  // State() only reads members when given a writer
    } else if constexpr (requires {
                           v.rows();
                           v.cols();
                           v.data();
                         }) {
      words_.push_back(v.rows());
      words_.push_back(v.cols());
      for (Eigen::Index i = 0; i < v.size(); ++i) Put(v.data()[i]);
    } else {  // std::vector, std::deque, std::array
      words_.push_back(static_cast<std::int64_t>(v.size()));
      for (const auto& x : v) Put(x);
    }
  }
  std::vector<std::int64_t> words_;
};

class StateReader {
 public:
  explicit StateReader(const std::vector<std::int64_t>& words) : words_(words) {}
  template <typename... T>
  void operator()(T&... values) {
    (Get(values), ...);
  }
  const Status& status() const { return status_; }
  // Ok only if every word was read (a longer snapshot belongs to something else).
  Status Finish() const {
    if (!status_.ok()) return status_;
    if (pos_ != words_.size())
      return DataLoss("state snapshot has " + std::to_string(words_.size() - pos_) +
                      " words left over (written by another configuration?)");
    return Status::Ok();
  }

 private:
  bool Next(std::int64_t* w) {
    if (!status_.ok()) return false;
    if (pos_ >= words_.size()) {
      status_ = DataLoss("state snapshot ends early (written by another configuration?)");
      return false;
    }
    *w = words_[pos_++];
    return true;
  }
  void Fail(const std::string& what) {
    if (status_.ok()) status_ = FailedPrecondition("state snapshot: " + what);
  }
  template <typename T>
  void Get(T& v) {
    std::int64_t w = 0;
    if constexpr (std::is_same_v<T, double>) {
      if (Next(&w)) v = std::bit_cast<double>(w);
    } else if constexpr (std::is_same_v<T, float>) {
      if (Next(&w)) v = std::bit_cast<float>(static_cast<std::int32_t>(w));
    } else if constexpr (std::is_integral_v<T> || std::is_enum_v<T>) {
      if (Next(&w)) v = static_cast<T>(w);
    } else if constexpr (requires { v.State(*this); }) {
      v.State(*this);
    } else if constexpr (requires {
                           v.rows();
                           v.cols();
                           v.data();
                         }) {
      std::int64_t rows = 0, cols = 0;
      if (!Next(&rows) || !Next(&cols)) return;
      // Each side at most the snapshot's length before multiplying (no overflow).
      const auto n = static_cast<std::int64_t>(words_.size());
      if (rows < 0 || cols < 0 || rows > n || cols > n || rows * cols > n)
        return Fail("bad matrix size");
      if (rows != v.rows() || cols != v.cols()) {
        if constexpr (T::RowsAtCompileTime == Eigen::Dynamic &&
                      T::ColsAtCompileTime == Eigen::Dynamic) {
          if (v.size() != 0)
            return Fail("matrix of " + std::to_string(rows) + " x " + std::to_string(cols) +
                        ", expected " + std::to_string(v.rows()) + " x " +
                        std::to_string(v.cols()));
          v.resize(rows, cols);
        } else if constexpr (T::ColsAtCompileTime == 1 || T::RowsAtCompileTime == 1) {
          if (v.size() != 0 || (rows != 1 && cols != 1))
            return Fail("vector of " + std::to_string(rows * cols) + ", expected " +
                        std::to_string(v.size()));
          v.resize(rows * cols);
        } else {
          return Fail("fixed-size matrix of another size");
        }
      }
      for (Eigen::Index i = 0; i < v.size(); ++i) Get(v.data()[i]);
    } else {  // std::vector, std::deque (resized if their elements can be), std::array
      std::int64_t n = 0;
      if (!Next(&n)) return;
      if (n < 0 || n > static_cast<std::int64_t>(words_.size())) return Fail("bad list size");
      if constexpr (requires { v.resize(std::size_t{0}); } &&
                    std::is_default_constructible_v<typename T::value_type>) {
        v.resize(static_cast<std::size_t>(n));
      } else if (n != static_cast<std::int64_t>(v.size())) {
        return Fail("list of " + std::to_string(n) + ", expected " + std::to_string(v.size()));
      }
      for (auto& x : v) Get(x);
    }
  }
  const std::vector<std::int64_t>& words_;
  std::size_t pos_ = 0;
  Status status_ = Status::Ok();
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_STATE_H_
