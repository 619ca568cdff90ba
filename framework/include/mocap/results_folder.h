// Folders that mocap writes into and must never take from the user: the results folder of
// `mocap run` (ownership, one writer at a time) and the private work folders of a process
// (".NAME.partial<PID>"), which a killed process leaves behind.
#pragma once

#include <string>

namespace mocap {

// The file that marks a results folder as made by mocap; a folder without it, the lock file or an
// older summary.json that holds anything is the user's and is refused.
inline constexpr const char* kResultsMarker = ".mocap_results";
// The lock file of a results folder: flock()ed by the writer, holding the writer's PID.
inline constexpr const char* kResultsLock = ".mocap.lock";

// Throws std::runtime_error naming `dir` when it is a file, or an existing folder that holds
// something mocap did not write (no marker, no summary.json, not empty). Writes nothing.
void CheckResultsFolder(const std::string& dir);

// One writer per results folder. The constructor checks the folder (CheckResultsFolder),
// creates it, takes an exclusive flock() on its lock file (writing its PID there), writes the
// marker and removes the private work folders and temporaries of dead writers. A lock held by a
// live process is refused with an error naming that PID, or, with `wait`, waited for; the kernel
// releases the lock of a process that dies however it dies (kill -9 included), so a stale lock
// file is simply taken over. `created()` tells whether this writer made the folder.
class ResultsFolderLock {
 public:
  ResultsFolderLock(const std::string& dir, bool wait, bool quiet);
  ~ResultsFolderLock();
  ResultsFolderLock(const ResultsFolderLock&) = delete;
  ResultsFolderLock& operator=(const ResultsFolderLock&) = delete;
  bool created() const { return created_; }

 private:
  std::string dir_;
  int fd_ = -1;
  bool created_ = false;
};

// True when a process with this PID exists (kill(pid, 0) does not say ESRCH).
bool ProcessAlive(long pid);

// The private work folder of this process for `target` (a sibling: ".NAME.partial<PID>").
std::string PrivateFolderFor(const std::string& target);
// Removes the private work folders for `target` of processes that no longer exist; returns how
// many were removed. Folders of live processes (a concurrent synthesis) are left alone.
int RemoveStalePrivateFolders(const std::string& target);

}  // namespace mocap
