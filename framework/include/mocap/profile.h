// A tiny stage profiler: where the time of a frame goes (`mocap bench` prints it).
//
//   { profile::Scope scope("evaluate/contours"); SynthesizeContourFragments(...); }
//
// Always compiled, off by default. Disabled, a Scope costs one relaxed atomic load (no clock
// call, no function call). Enabled, it reads steady_clock at entry and exit and adds the time to
// its thread's table (no lock, no allocation after a stage's first call on a thread); Collect
// sums the tables of all threads, those still running and those that ended. A stage is named by
// a string literal (or any string that outlives the profiler), "group/what" by convention, e.g.
// "prepare/foreground"; names are compared by content when collected. Nested scopes are
// inclusive: a parent's time includes its children's. With several threads a stage's seconds are
// the sum over threads (CPU time, not wall time).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace mocap::profile {

namespace detail {
extern std::atomic<bool> enabled;
// Adds (now - start) to `stage` in the calling thread's table.
void Record(const char* stage, std::chrono::steady_clock::time_point start);
}  // namespace detail

// Turns recording on or off for all threads. Scopes open when it changes record as they were
// opened (a scope opened while enabled records at its exit).
void Enable(bool on);
inline bool Enabled() { return detail::enabled.load(std::memory_order_relaxed); }

// Times its own lifetime as one call of `stage`.
class Scope {
 public:
  explicit Scope(const char* stage) : stage_(Enabled() ? stage : nullptr) {
    if (stage_) start_ = std::chrono::steady_clock::now();
  }
  ~Scope() {
    if (stage_) detail::Record(stage_, start_);
  }
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;

 private:
  const char* stage_;
  std::chrono::steady_clock::time_point start_;
};

struct StageTime {
  std::string stage;
  double seconds = 0;  // summed over calls and threads
  std::int64_t calls = 0;
};

// Every stage recorded since the last Reset (or the start), summed over all threads, sorted by
// name. Safe to call while other threads record (their calls in flight may or may not count).
std::vector<StageTime> Collect();
// Forgets everything recorded so far, on all threads.
void Reset();

}  // namespace mocap::profile
