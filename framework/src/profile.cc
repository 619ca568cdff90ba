#include "mocap/profile.h"

#include <map>
#include <mutex>

namespace mocap::profile {

namespace detail {
std::atomic<bool> enabled{false};
}  // namespace detail

namespace {

// One stage in one thread's table. Only the owning thread writes (load + store, no
// read-modify-write); Collect reads from other threads, hence the atomics (relaxed).
struct Entry {
  std::atomic<const char*> name{nullptr};
  std::atomic<std::int64_t> ns{0};
  std::atomic<std::int64_t> calls{0};
};

// A thread's table: a fixed array, so that the owner can append while Collect reads (the owner
// fills an entry, then publishes it by incrementing `size`). Past the last slot, stages share
// the last entry under kOverflow.
constexpr int kMaxStages = 128;
constexpr const char* kOverflow = "profile/other_stages";

struct Table {
  Entry entries[kMaxStages];
  std::atomic<int> size{0};
};

struct Totals {
  std::int64_t ns = 0;
  std::int64_t calls = 0;
};
using TotalsByName = std::map<std::string, Totals>;

// The tables of the running threads, what the ended ones recorded, and the totals at the last
// Reset (Collect reports the difference, so Reset never writes into another thread's table).
// Never destroyed: threads may end after static destruction began.
struct Registry {
  std::mutex mu;
  std::vector<Table*> live;
  TotalsByName retired;
  TotalsByName baseline;
};

Registry& TheRegistry() {
  static Registry* registry = new Registry;
  return *registry;
}

void AddTable(const Table& t, TotalsByName* out) {
  const int n = t.size.load(std::memory_order_acquire);
  for (int i = 0; i < n; ++i) {
    Totals& sum = (*out)[t.entries[i].name.load(std::memory_order_relaxed)];
    sum.ns += t.entries[i].ns.load(std::memory_order_relaxed);
    sum.calls += t.entries[i].calls.load(std::memory_order_relaxed);
  }
}

// Everything recorded since the start. Call with the registry's mutex held.
TotalsByName TotalsLocked(const Registry& r) {
  TotalsByName out = r.retired;
  for (const Table* t : r.live) AddTable(*t, &out);
  return out;
}

// Registers the calling thread's table on its first use; at the thread's end, moves its totals
// into the registry and frees it.
struct ThreadTable {
  Table* table = new Table;
  ThreadTable() {
    Registry& r = TheRegistry();
    std::lock_guard<std::mutex> lock(r.mu);
    r.live.push_back(table);
  }
  ~ThreadTable() {
    Registry& r = TheRegistry();
    std::lock_guard<std::mutex> lock(r.mu);
    AddTable(*table, &r.retired);
    for (size_t i = 0; i < r.live.size(); ++i) {
      if (r.live[i] != table) continue;
      r.live[i] = r.live.back();
      r.live.pop_back();
      break;
    }
    delete table;
  }
  ThreadTable(const ThreadTable&) = delete;
  ThreadTable& operator=(const ThreadTable&) = delete;
};

Entry& EntryOf(Table& t, const char* stage) {
  const int n = t.size.load(std::memory_order_relaxed);
  for (int i = 0; i < n; ++i) {
    if (t.entries[i].name.load(std::memory_order_relaxed) == stage) return t.entries[i];
  }
  if (n == kMaxStages) return t.entries[kMaxStages - 1];  // already kOverflow
  Entry& e = t.entries[n];
  e.name.store(n == kMaxStages - 1 ? kOverflow : stage, std::memory_order_relaxed);
  t.size.store(n + 1, std::memory_order_release);
  return e;
}

}  // namespace

namespace detail {

void Record(const char* stage, std::chrono::steady_clock::time_point start) {
  const std::int64_t ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start)
          .count();
  thread_local ThreadTable mine;
  Entry& e = EntryOf(*mine.table, stage);
  e.ns.store(e.ns.load(std::memory_order_relaxed) + ns, std::memory_order_relaxed);
  e.calls.store(e.calls.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
}

}  // namespace detail

void Enable(bool on) { detail::enabled.store(on, std::memory_order_relaxed); }

std::vector<StageTime> Collect() {
  Registry& r = TheRegistry();
  TotalsByName now;
  {
    std::lock_guard<std::mutex> lock(r.mu);
    now = TotalsLocked(r);
    for (const auto& [name, base] : r.baseline) {
      Totals& t = now[name];
      t.ns -= base.ns;
      t.calls -= base.calls;
    }
  }
  std::vector<StageTime> out;
  for (const auto& [name, t] : now) {
    if (t.calls > 0) out.push_back({name, t.ns * 1e-9, t.calls});
  }
  return out;
}

void Reset() {
  Registry& r = TheRegistry();
  std::lock_guard<std::mutex> lock(r.mu);
  r.baseline = TotalsLocked(r);
}

}  // namespace mocap::profile
