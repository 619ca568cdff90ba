#include "mocap/io.h"

#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace mocap {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

// A temporary path next to `path`, unique across processes (pid) and threads (counter), so
// concurrent writers of different files (or even the same file) never share a temporary. The
// leading dot hides it from casual listings; `extension` is appended so that writers that pick
// the format from the name (cv::imwrite) still see the real one.
std::string TempPath(const fs::path& path, const std::string& extension) {
  static std::atomic<unsigned long long> counter{0};
  const unsigned long long id = counter.fetch_add(1, std::memory_order_relaxed);
  const std::string name = "." + path.filename().string() + ".tmp." +
                           std::to_string(static_cast<long long>(::getpid())) + "." +
                           std::to_string(id) + extension;
  return (path.parent_path() / name).string();
}

void CreateParent(const fs::path& path) {
  const fs::path parent = path.parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  fs::create_directories(parent, ec);
  // create_directories may report an error when another thread created the folder first, so
  // the folder's existence is the real criterion.
  if (ec && !fs::is_directory(parent)) {
    Fail(path.string(), "cannot create folder " + parent.string() + ": " + ec.message());
  }
}

void RemoveQuietly(const std::string& path) {
  std::error_code ec;
  fs::remove(path, ec);
}

// Moves the finished temporary over the destination; rename within one folder is atomic on
// POSIX, which is the whole point of the temporary.
void Commit(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    RemoveQuietly(tmp);
    Fail(path, std::string("cannot rename temporary file into place: ") + std::strerror(err));
  }
}

// Why a file cannot be made in `path`'s folder ("" when one can): writers like cv::imwrite
// only say that they failed, so try it ourselves and keep errno.
std::string FolderProblem(const fs::path& path) {
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  const std::string probe = TempPath(path, ".probe");
  std::FILE* f = std::fopen(probe.c_str(), "wb");
  if (f == nullptr) {
    return "cannot create files in " + folder.string() + ": " + std::strerror(errno);
  }
  std::fclose(f);
  RemoveQuietly(probe);
  return "";
}

}  // namespace

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  if (path.empty()) Fail(path, "empty path");
  const fs::path p(path);
  CreateParent(p);
  const std::string tmp = TempPath(p, "");
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    Fail(path, std::string("cannot create temporary file ") + tmp + ": " + std::strerror(errno));
  }
  const size_t written = contents.empty() ? 0 : std::fwrite(contents.data(), 1, contents.size(), f);
  const int write_errno = errno;
  // fclose flushes; a full disk often only shows up here.
  const bool closed = std::fclose(f) == 0;
  if (written != contents.size() || !closed) {
    const int err = written != contents.size() ? write_errno : errno;
    RemoveQuietly(tmp);
    Fail(path, std::string("cannot write: ") + std::strerror(err));
  }
  Commit(tmp, path);
}

void WriteFileAtomicWith(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write) {
  if (path.empty()) Fail(path, "empty path");
  const fs::path p(path);
  CreateParent(p);
  const std::string tmp = TempPath(p, p.extension().string());
  // The path once, then why: the writer's own reason and, when it is the folder, the folder's.
  auto fail = [&](const std::string& reason) {
    RemoveQuietly(tmp);
    const std::string folder = FolderProblem(p);
    Fail(path, "cannot write: " + reason + (folder.empty() ? "" : " (" + folder + ")"));
  };
  try {
    write(tmp);
  } catch (const std::exception& e) {
    fail(e.what());
  } catch (...) {
    RemoveQuietly(tmp);
    throw;
  }
  // Callbacks like cv::imwrite report failure by a return value the callback may ignore;
  // a missing temporary is the one failure we can always detect.
  std::error_code ec;
  if (!fs::is_regular_file(tmp, ec)) fail("the writer did not produce the file");
  Commit(tmp, path);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  // A folder opens fine as an ifstream on Linux and only fails on read, so reject it here.
  std::error_code ec;
  if (!in || fs::is_directory(path, ec)) Fail(path, "cannot read");
  std::ostringstream out;
  out << in.rdbuf();
  if (in.bad()) Fail(path, "cannot read");
  return out.str();
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
    start = end + 1;
  }
  return lines;
}

std::vector<double> ParseNumbers(const std::string& path, const std::string& text) {
  std::vector<double> numbers;
  size_t i = 0;
  while (i < text.size()) {
    if (std::isspace(static_cast<unsigned char>(text[i]))) {
      ++i;
      continue;
    }
    size_t end = i;
    while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end]))) ++end;
    const std::string token = text.substr(i, end - i);
    char* parse_end = nullptr;
    const double value = std::strtod(token.c_str(), &parse_end);
    if (parse_end != token.c_str() + token.size() || !std::isfinite(value)) {
      Fail(path, "number " + std::to_string(numbers.size() + 1) + " is not a finite number: '" +
                     token + "'");
    }
    numbers.push_back(value);
    i = end;
  }
  return numbers;
}

void LogLine(const std::string& line) {
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  std::cerr << line << std::endl;
}

}  // namespace mocap
