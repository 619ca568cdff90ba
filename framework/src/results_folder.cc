#include "mocap/results_folder.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "mocap/io.h"

namespace mocap {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

// ".NAME.partial<digits>" or ".NAME.tmp.<pid>.<n>[.ext]": what our writers leave when killed.
bool IsPrivateWorkName(const std::string& name) {
  if (name.size() < 2 || name[0] != '.') return false;
  const size_t partial = name.rfind(".partial");
  if (partial != std::string::npos && partial > 0) {
    const std::string pid = name.substr(partial + 8);
    if (pid.find_first_not_of("0123456789") == std::string::npos) return true;
  }
  return name.find(".tmp.") != std::string::npos;
}

// The PID at the end of ".NAME.partial<PID>", or -1.
long PartialPid(const std::string& name, const std::string& prefix) {
  if (name.rfind(prefix, 0) != 0) return -1;
  const std::string digits = name.substr(prefix.size());
  if (digits.empty() || digits.size() > 9 ||
      digits.find_first_not_of("0123456789") != std::string::npos)
    return -1;
  return std::stol(digits);
}

fs::path Target(const std::string& target) {
  fs::path t = fs::absolute(fs::path(target)).lexically_normal();
  if (!t.has_filename()) t = t.parent_path();  // "dir/" names dir
  return t;
}

}  // namespace

void CheckResultsFolder(const std::string& dir) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (!fs::exists(st)) return;
  if (!fs::is_directory(st)) {
    Fail(dir, "is a file, not a results folder; choose another --out (or /output/dir)");
  }
  // The lock file is the first thing a writer creates in a new folder (see the constructor).
  for (const char* ours : {kResultsMarker, kResultsLock, "summary.json"}) {
    if (fs::exists(fs::path(dir) / ours)) return;
  }
  if (!fs::is_empty(dir, ec)) {
    Fail(dir,
         "exists and holds files mocap did not write (no " + std::string(kResultsMarker) +
             " or summary.json); nothing in it is touched: choose another --out (or /output/dir)");
  }
}

ResultsFolderLock::ResultsFolderLock(const std::string& dir, bool wait, bool quiet) : dir_(dir) {
  CheckResultsFolder(dir);
  std::error_code ec;
  created_ = !fs::exists(dir, ec);
  fs::create_directories(dir, ec);
  if (ec && !fs::is_directory(dir)) Fail(dir, "cannot create the results folder: " + ec.message());
  const std::string lock = (fs::path(dir) / kResultsLock).string();
  fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) Fail(lock, std::string("cannot open the lock file: ") + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[32] = {0};
    const ssize_t n = ::pread(fd_, buf, sizeof(buf) - 1, 0);
    std::string owner = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "?";
    owner = owner.substr(0, owner.find('\n'));
    if (err == EWOULDBLOCK && wait) {
      if (!quiet) LogLine(dir + ": waiting for the mocap writing here (pid " + owner + ")");
      while (::flock(fd_, LOCK_EX) != 0 && errno == EINTR) {
      }
    } else {
      ::close(fd_);
      fd_ = -1;
      if (err != EWOULDBLOCK) Fail(lock, std::string("cannot lock: ") + std::strerror(err));
      Fail(dir, "another mocap (pid " + owner +
                    ") is writing into this results folder; wait for it to finish (--wait) or "
                    "choose another --out");
    }
  }
  // We hold the lock: our PID in the file for whoever is refused next.
  const std::string pid = std::to_string(static_cast<long>(::getpid())) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) < 0) {
    // The PID is a courtesy for the refused writer's message; the lock itself holds.
  }
  if (!fs::exists(fs::path(dir) / kResultsMarker)) {
    WriteFileAtomic((fs::path(dir) / kResultsMarker).string(),
                    "This folder holds results written by `mocap run`.\n");
  }
  // With the folder locked, every private work folder or temporary in it is a dead writer's.
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (IsPrivateWorkName(entry.path().filename().string())) fs::remove_all(entry.path(), ec);
  }
}

ResultsFolderLock::~ResultsFolderLock() {
  if (fd_ >= 0) ::close(fd_);  // closing releases the flock; the file stays (harmless)
}

bool ProcessAlive(long pid) {
  if (pid <= 0) return false;
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH;
}

std::string PrivateFolderFor(const std::string& target) {
  const fs::path t = Target(target);
  return (t.parent_path() / ("." + t.filename().string() + ".partial" +
                             std::to_string(static_cast<long>(::getpid()))))
      .string();
}

int RemoveStalePrivateFolders(const std::string& target) {
  const fs::path t = Target(target);
  const std::string prefix = "." + t.filename().string() + ".partial";
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(t.parent_path(), ec)) {
    const long pid = PartialPid(entry.path().filename().string(), prefix);
    if (pid < 0 || pid == static_cast<long>(::getpid()) || ProcessAlive(pid)) continue;
    std::error_code rm;
    fs::remove_all(entry.path(), rm);
    if (!rm) ++removed;
  }
  return removed;
}

}  // namespace mocap
