// Shared helpers of the libFuzzer targets: a cursor that turns arbitrary bytes
// into numbers (never reading past the end), and the one rule every target
// enforces: the library either returns or throws bevstruct::Error / IoError;
// anything else (a crash, a sanitizer report, another exception) is a bug.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

namespace fuzz {

class Bytes {
 public:
  Bytes(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  std::size_t left() const { return n_ - i_; }
  std::uint8_t u8() { return i_ < n_ ? d_[i_++] : 0; }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v |= std::uint32_t(u8()) << (8 * k);
    return v;
  }
  /// Any float, NaN and Inf included (raw bits).
  float raw_f32() {
    const std::uint32_t b = u32();
    float f;
    std::memcpy(&f, &b, 4);
    return f;
  }
  /// Mostly tame numbers in [lo, hi]; 1 in 16 a raw float (NaN, Inf, huge, tiny).
  float f32(float lo, float hi) {
    if ((u8() & 15) == 0) return raw_f32();
    return lo + (hi - lo) * float(u32() & 0xffffff) / float(0xffffff);
  }
  /// An integer in [lo, hi].
  int range(int lo, int hi) { return lo + int(u32() % std::uint32_t(hi - lo + 1)); }
  const std::uint8_t* rest() const { return d_ + i_; }

 private:
  const std::uint8_t* d_;
  std::size_t n_;
  std::size_t i_ = 0;
};

}  // namespace fuzz
