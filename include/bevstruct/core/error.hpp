#pragma once
/// @file
/// Two tiers of checks (see docs/ERRORS in README):
///  - BEVSTRUCT_CHECK(cond, msg): always on. Guards user input and throws
///    bevstruct::Error (a std::invalid_argument, so Python sees ValueError).
///  - BEVSTRUCT_ASSERT(cond): internal invariants, compiled out with NDEBUG.
/// Corrupt files and models throw bevstruct::IoError (std::runtime_error,
/// Python RuntimeError). The library never prints and returns a default.

#include <cassert>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace bevstruct {

/// Bad input or an absurd parameter. The message names the argument.
class Error : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A file, stream or model that cannot be read or is corrupt.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {
template <class... Args>
inline std::string concat(const Args&... args) {
  std::ostringstream os;
  os.precision(9);
  (os << ... << args);
  return os.str();
}
}  // namespace detail

}  // namespace bevstruct

/// Always-on input check: throws bevstruct::Error with the streamed message.
/// Usage: BEVSTRUCT_CHECK(res > 0, "resolution_m_per_px must be > 0, got " << res);
#define BEVSTRUCT_CHECK(cond, msg)                                   \
  do {                                                               \
    if (!(cond)) {                                                   \
      std::ostringstream bevstruct_os_;                              \
      bevstruct_os_.precision(9);                                    \
      bevstruct_os_ << msg;                                          \
      throw ::bevstruct::Error(bevstruct_os_.str());                 \
    }                                                                \
  } while (0)

/// Always-on I/O check: throws bevstruct::IoError.
#define BEVSTRUCT_CHECK_IO(cond, msg)                                \
  do {                                                               \
    if (!(cond)) {                                                   \
      std::ostringstream bevstruct_os_;                              \
      bevstruct_os_ << msg;                                          \
      throw ::bevstruct::IoError(bevstruct_os_.str());               \
    }                                                                \
  } while (0)

/// Internal invariant; compiled out in release (NDEBUG) builds.
#define BEVSTRUCT_ASSERT(cond) assert(cond)

namespace bevstruct {
/// Throws bevstruct::Error naming `what` unless `v` is finite.
template <class T>
inline void check_finite(T v, const char* what) {
  BEVSTRUCT_CHECK(std::isfinite(v), what << " must be finite, got " << v);
}
/// Throws unless `v` is finite and > 0.
template <class T>
inline void check_positive(T v, const char* what) {
  BEVSTRUCT_CHECK(std::isfinite(v) && v > T(0), what << " must be finite and > 0, got " << v);
}
/// Throws unless `v` is finite and >= 0.
template <class T>
inline void check_non_negative(T v, const char* what) {
  BEVSTRUCT_CHECK(std::isfinite(v) && v >= T(0), what << " must be finite and >= 0, got " << v);
}
}  // namespace bevstruct
