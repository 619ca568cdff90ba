// Private to the synthesizer (synth*.cc): deterministic randomness.
#pragma once

#include <algorithm>
#include <cstdint>
#include <random>

namespace mocap::synth_internal {

// ---- Deterministic randomness ------------------------------------------------------------------
//
// Every random quantity is a function of (seed, purpose, frame, camera) through a hash, never of
// a generator shared between threads, so the output does not depend on the scheduling.

// The SplitMix64 finaliser: nearby inputs (frame n and n + 1) give unrelated outputs.
inline uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

inline uint64_t Hash(uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0) {
  return Mix(Mix(Mix(Mix(a) ^ b) ^ c) ^ d);
}

// Purposes, so that the room, the clothes and the noise of one seed are independent streams.
enum Salt : uint64_t {
  kSaltRoom = 0x100,
  kSaltClothes = 0x200,
  kSaltFrameNoise = 0x300,
  kSaltBackgroundNoise = 0x400,
  kSaltTiles = 0x500,
};

// Uniform in [0, 1) from a hash value.
inline double HashUnit(uint64_t h) { return static_cast<double>(Mix(h) >> 11) * 0x1.0p-53; }

// Layout randomness. std::mt19937_64's output is fixed by the standard (the <random>
// distributions are not), so the same seed builds the same room with every standard library.
class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Inclusive range.
  int Int(int lo, int hi) { return std::min(hi, lo + static_cast<int>(Uniform() * (hi - lo + 1))); }
  bool Chance(double p) { return Uniform() < p; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace mocap::synth_internal
