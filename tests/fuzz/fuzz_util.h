// What every fuzz target shares: the rule for which exceptions are a normal answer to bad input,
// and a per-process scratch file for readers that take a path.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <new>
#include <nlohmann/json.hpp>
#include <string>

namespace mocap_fuzz {

[[noreturn]] inline void Defect(const char* kind, const char* what) {
  std::fprintf(stderr, "fuzz defect: %s: %s\n", kind, what);
  std::abort();
}

// Runs `body`. Bad input must end in one of our exceptions with our one-line message (the
// README's error contract); these are defects instead, and abort so that libFuzzer keeps the
// input: running out of memory (std::bad_alloc: the input made us allocate without bound), a
// nlohmann::json exception escaping our API (the library's text instead of ours), and an empty
// or multi-line message.
template <class Body>
int Guarded(Body&& body) {
  try {
    body();
  } catch (const std::bad_alloc& e) {
    Defect("std::bad_alloc", e.what());
  } catch (const nlohmann::json::exception& e) {
    Defect("nlohmann::json exception escaped", e.what());
  } catch (const std::exception& e) {
    const char* what = e.what();
    if (what == nullptr || *what == '\0') Defect("empty error message", "");
    if (std::strchr(what, '\n') != nullptr) Defect("multi-line error message", what);
  }
  return 0;
}

// A folder of this process's own in /dev/shm (tmpfs: no disk writes per execution), so that
// parallel fuzzer jobs (-jobs=N) do not overwrite each other's inputs; removed at exit (run.sh
// removes what a crashed process leaves).
inline const std::string& ScratchDir() {
  // Never freed: the exit handler below runs after function-local statics are destroyed.
  static const std::string* const dir = [] {
    auto* d = new std::string("/dev/shm/mocap_fuzz_" + std::to_string(getpid()));
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return d;
  }();
  return *dir;
}

inline std::string ScratchPath(const std::string& name) { return ScratchDir() + "/" + name; }

inline void WriteBytes(const std::string& path, const std::uint8_t* data, size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) Defect("cannot write the scratch file", path.c_str());
}

}  // namespace mocap_fuzz
