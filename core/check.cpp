#include "core/check.h"

#include <cstdio>
#include <cstdlib>

namespace tailsafe::core::internal {

CheckFailure::CheckFailure(const char* file, int line, const char* condition) {
  message_ << "tailsafe: CHECK failed at " << file << ":" << line << ": " << condition << " ";
}

CheckFailure::~CheckFailure() {
  std::fprintf(stderr, "%s\n", message_.str().c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace tailsafe::core::internal
