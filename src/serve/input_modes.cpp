// The input manipulations of PVM_SPEC.md §8.1 (flags[0] of the reference's manager).
#include <algorithm>
#include <cstring>

#include "pvm/serve_control.h"

namespace pvm {

const char* to_string(InputMode m) {
  switch (m) {
    case InputMode::kNone:
      return "none";
    case InputMode::kDream:
      return "dream";
    case InputMode::kBlindspot:
      return "blindspot";
    case InputMode::kGray:
      return "gray";
    case InputMode::kNoise:
      return "noise";
    case InputMode::kNoiseSpot:
      return "noise_spot";
    case InputMode::kInverseSpot:
      return "inverse_spot";
    case InputMode::kPartialDream:
      return "partial_dream";
    case InputMode::kBlinks:
      return "blinks";
    case InputMode::kNoisySignal:
      return "noisy_signal";
    case InputMode::kInverseSpotNoise:
      return "inverse_spot_noise";
    case InputMode::kDreamSpot:
      return "dream_spot";
    case InputMode::kDeepDream:
      return "deep_dream";
  }
  return "?";
}

namespace {

// splitmix64: a small, well-mixed stream; seeded per step so the noise is reproducible.
struct Stream {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
};

}  // namespace

void apply_input_mode(InputMode mode, const uint8_t* frame, const uint8_t* predicted, uint8_t* out, int side,
                      int channels, int64_t n, uint64_t seed, bool wrap) {
  const size_t total = static_cast<size_t>(side) * side * channels;
  std::memcpy(out, frame, total);
  // The "centre" is the square of half the frame height, centred (§8.1).
  const int half = side / 2, c0 = (side - half) / 2, c1 = c0 + half;
  Stream rng{seed * 0x2545f4914f6cdd1dULL ^ static_cast<uint64_t>(n) * 0x9e3779b97f4a7c15ULL ^ 0xd1b54a32d192ed03ULL};
  auto in_centre = [&](int r, int c) { return r >= c0 && r < c1 && c >= c0 && c < c1; };
  for (int r = 0; r < side; ++r) {
    for (int c = 0; c < side; ++c) {
      const bool centre = in_centre(r, c);
      for (int k = 0; k < channels; ++k) {
        const size_t i = (static_cast<size_t>(r) * side + c) * channels + k;
        switch (mode) {
          case InputMode::kNone:
          case InputMode::kDeepDream:  // a network mode, the frame stays
            break;
          case InputMode::kDream:
            out[i] = predicted[i];
            break;
          case InputMode::kBlindspot:
            if (centre) out[i] = 127;
            break;
          case InputMode::kGray:
            out[i] = 127;
            break;
          case InputMode::kNoise:
            out[i] = static_cast<uint8_t>(rng.next() >> 56);
            break;
          case InputMode::kNoiseSpot:
            if (centre) out[i] = static_cast<uint8_t>(rng.next() >> 56);
            break;
          case InputMode::kInverseSpot:
            if (!centre) out[i] = 127;
            break;
          case InputMode::kPartialDream:
            if (!centre) out[i] = predicted[i];
            break;
          case InputMode::kBlinks:
            if (n % 20 == 0 || n % 20 == 1) out[i] = predicted[i];
            break;
          case InputMode::kNoisySignal: {
            const int v = static_cast<int>(frame[i]) - 32 + static_cast<int>(rng.next() >> 58);  // U[0,64)
            out[i] = wrap ? static_cast<uint8_t>(v & 255) : static_cast<uint8_t>(std::clamp(v, 0, 255));
            break;
          }
          case InputMode::kInverseSpotNoise:
            if (!centre) out[i] = static_cast<uint8_t>(rng.next() >> 56);
            break;
          case InputMode::kDreamSpot:
            if (centre) out[i] = predicted[i];
            break;
        }
      }
    }
  }
}

}  // namespace pvm
