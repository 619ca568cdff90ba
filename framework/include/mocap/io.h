// Small file helpers: atomic writes, clear errors.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace mocap {

// Writes `contents` to `path` through a temporary file in the same folder and a rename, so a
// crash never leaves a half-written file. Throws std::runtime_error naming the path.
void WriteFileAtomic(const std::string& path, const std::string& contents);
// Same, but lets `write` produce the file at the temporary path (for cv::imwrite and the like).
// `write` throws with the reason, without the path; the error reads "PATH: cannot write: REASON"
// plus why the folder takes no files, when that is the cause.
void WriteFileAtomicWith(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write);
// One line to stderr, whole even when several threads log at once (progress lines).
void LogLine(const std::string& line);

// Whole file as a string; throws std::runtime_error("PATH: cannot read") when missing.
std::string ReadFile(const std::string& path);

// The lines of `text` (split on '\n', a trailing '\r' removed; no entry after a final newline).
std::vector<std::string> SplitLines(const std::string& text);
// Every whitespace-separated token of `text` as a finite double. strtod with a full-token check
// (rather than iostream extraction), so that "1.5abc" is an error and not two tokens. Throws
// std::runtime_error "PATH: number K is not a finite number: 'TOKEN'" (K from 1).
std::vector<double> ParseNumbers(const std::string& path, const std::string& text);

}  // namespace mocap
