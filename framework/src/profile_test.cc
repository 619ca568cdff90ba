#include "mocap/profile.h"

#include <gtest/gtest.h>

#include <thread>

namespace mocap::profile {
namespace {

// The collected entry of `stage` (calls 0 when absent).
StageTime Find(const std::vector<StageTime>& times, const std::string& stage) {
  for (const StageTime& t : times) {
    if (t.stage == stage) return t;
  }
  return {stage, 0, 0};
}

// Each test starts with a clean, enabled profiler and leaves it disabled.
class Profile : public ::testing::Test {
 protected:
  void SetUp() override {
    Reset();
    Enable(true);
  }
  void TearDown() override {
    Enable(false);
    Reset();
  }
};

// Work the compiler cannot remove, so that a scope lasts a measurable time.
double Spin(int n) {
  volatile double x = 0;
  for (int i = 0; i < n; ++i) x = x + 1e-9 * i;
  return x;
}

TEST_F(Profile, NestedScopesAreInclusiveAndCounted) {
  for (int i = 0; i < 3; ++i) {
    Scope outer("test/outer");
    Spin(1000);
    for (int k = 0; k < 2; ++k) {
      Scope inner("test/inner");
      Spin(1000);
    }
  }
  const auto times = Collect();
  const StageTime outer = Find(times, "test/outer"), inner = Find(times, "test/inner");
  EXPECT_EQ(outer.calls, 3);
  EXPECT_EQ(inner.calls, 6);
  EXPECT_GT(inner.seconds, 0);
  EXPECT_GE(outer.seconds, inner.seconds);  // the parent includes its children
}

TEST_F(Profile, DisabledRecordsNothing) {
  Enable(false);
  EXPECT_FALSE(Enabled());
  for (int i = 0; i < 5; ++i) Scope scope("test/disabled");
  std::thread([] { Scope scope("test/disabled"); }).join();
  EXPECT_TRUE(Collect().empty());
  // A scope opened while disabled does not record even if profiling starts before it closes.
  {
    Scope scope("test/disabled");
    Enable(true);
  }
  EXPECT_EQ(Find(Collect(), "test/disabled").calls, 0);
}

TEST_F(Profile, SumsThreadsIncludingThoseThatEnded) {
  // Two threads that end before Collect, and this thread; the same stage name from two literals
  // (possibly two addresses) is one stage.
  auto work = [](int calls) {
    for (int i = 0; i < calls; ++i) Scope scope("test/shared");
    Scope own("test/worker");
  };
  std::thread a(work, 10), b(work, 20);
  a.join();
  b.join();
  const std::string name = "test/shared";  // a third, non-literal copy of the name
  for (int i = 0; i < 5; ++i) Scope scope(name.c_str());
  const auto times = Collect();
  EXPECT_EQ(Find(times, "test/shared").calls, 35);
  EXPECT_EQ(Find(times, "test/worker").calls, 2);
  // Collected twice, the same (the ended threads' tables are kept, not consumed).
  EXPECT_EQ(Find(Collect(), "test/shared").calls, 35);
}

TEST_F(Profile, CollectsWhileAnotherThreadRecords) {
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> done{0};
  std::thread worker([&] {
    while (!stop.load()) {
      Scope scope("test/running");
      done.fetch_add(1);
    }
  });
  while (done.load() < 100) std::this_thread::yield();
  const std::int64_t seen = Find(Collect(), "test/running").calls;
  EXPECT_GT(seen, 0);
  stop = true;
  worker.join();
  EXPECT_EQ(Find(Collect(), "test/running").calls, done.load());
}

TEST_F(Profile, ResetForgetsAllThreads) {
  std::thread([] {
    for (int i = 0; i < 4; ++i) Scope scope("test/reset");
  }).join();
  { Scope scope("test/reset"); }
  EXPECT_EQ(Find(Collect(), "test/reset").calls, 5);
  Reset();
  EXPECT_TRUE(Collect().empty());
  // Recording after a Reset counts from zero, on a thread that recorded before and a new one.
  { Scope scope("test/reset"); }
  std::thread([] { Scope scope("test/reset"); }).join();
  const StageTime t = Find(Collect(), "test/reset");
  EXPECT_EQ(t.calls, 2);
  EXPECT_GE(t.seconds, 0);
}

}  // namespace
}  // namespace mocap::profile
