// Checks for programming errors (tier 1 of the three error tiers: checks, Status, UsageError).
//
// TS_CHECK(cond) << "context"; aborts with file, line, the condition and the streamed context
// when `cond` is false. It is for bugs only: bad user input is reported with a Status or, at I/O
// and configuration boundaries, an exception. The prefix avoids glog's CHECK (pulled in by Ceres).
#ifndef TAILSAFE_CORE_CHECK_H_
#define TAILSAFE_CORE_CHECK_H_

#include <sstream>

namespace tailsafe::core::internal {

// Collects the streamed message and aborts in its destructor.
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition);
  [[noreturn]] ~CheckFailure();
  std::ostream& stream() { return message_; }

 private:
  std::ostringstream message_;
};

}  // namespace tailsafe::core::internal

#define TS_CHECK(condition)   \
  if (condition) [[likely]] { \
  } else                      \
    ::tailsafe::core::internal::CheckFailure(__FILE__, __LINE__, #condition).stream()

#define TS_CHECK_EQ(a, b) TS_CHECK((a) == (b)) << "(" << (a) << " vs " << (b) << ") "
#define TS_CHECK_LE(a, b) TS_CHECK((a) <= (b)) << "(" << (a) << " vs " << (b) << ") "
#define TS_CHECK_LT(a, b) TS_CHECK((a) < (b)) << "(" << (a) << " vs " << (b) << ") "

#endif  // TAILSAFE_CORE_CHECK_H_
