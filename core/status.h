// Status and Result<T>: expected outcomes (tier 2 of the project's three error tiers).
//
// A numerical routine that can legitimately fail (a solver that did not converge, a non-finite
// loss, a file that does not parse) returns a Status naming what went wrong instead of throwing.
// std::expected is not in g++ 12, so Result<T> is a small variant of T and Status.
#ifndef TAILSAFE_CORE_STATUS_H_
#define TAILSAFE_CORE_STATUS_H_

#include <string>
#include <utility>
#include <variant>

#include "core/check.h"

namespace tailsafe::core {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,     // a value outside its documented range (names the field)
  kNotFound,            // a file or a name that does not exist
  kDataLoss,            // a truncated or corrupted file
  kFailedPrecondition,  // e.g. a checkpoint written for another architecture
  kNumerical,           // non-finite values, solver failure
  kIo,                  // the operating system refused a read or a write
  kInfeasible,  // a constraint set is empty (e.g. no safe action exists): not a solver failure
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "invalid argument: mlp.hidden must be positive" (or "ok").
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) {
  return {StatusCode::kInvalidArgument, std::move(m)};
}
inline Status DataLoss(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
inline Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status FailedPrecondition(std::string m) {
  return {StatusCode::kFailedPrecondition, std::move(m)};
}
inline Status NumericalError(std::string m) { return {StatusCode::kNumerical, std::move(m)}; }
inline Status IoError(std::string m) { return {StatusCode::kIo, std::move(m)}; }
inline Status Infeasible(std::string m) { return {StatusCode::kInfeasible, std::move(m)}; }

// Either a value or the Status explaining why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : data_(std::move(value)) {}        // NOLINT: implicit by design
  Result(Status status) : data_(std::move(status)) {  // NOLINT
    TS_CHECK(!std::get<Status>(data_).ok()) << "a Result holding a Status must hold an error";
  }

  bool ok() const { return std::holds_alternative<T>(data_); }
  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(data_);
  }
  T& value() {
    TS_CHECK(ok()) << status().ToString();
    return std::get<T>(data_);
  }
  const T& value() const {
    TS_CHECK(ok()) << status().ToString();
    return std::get<T>(data_);
  }

 private:
  std::variant<T, Status> data_;
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_STATUS_H_
