// Files in folders that someone else may have filled (issue 30, ADR 0108): a session
// folder handed over for --analyse, a --record folder that existed before the run.
//
// - Writes never go through what the folder already holds: a new file is created with
//   O_CREAT | O_EXCL | O_NOFOLLOW (a symlink, dangling or not, a FIFO, a device or a plain
//   file already there is refused), and a file that is replaced is written to a fresh
//   temporary beside it and renamed over the name, which replaces the directory entry (a
//   symlink there is replaced, never followed).
// - Reads open with O_NOFOLLOW | O_NONBLOCK (a FIFO cannot block the open), check that the
//   file is a regular file (fstat) no larger than the caller's cap, and only then read.
//
// Only the last path component is protected from links: the folder itself is named by the
// user. Errors are values: a message naming the path and the errno text (or the reason).
// Host code (allocates, blocks on the file system); never on the RT path. Thread-safe (no
// shared state).
#pragma once

#include <cstddef>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

namespace c3::app {

// A new regular file at `path` for writing (mode 0644 before the umask); fails if anything
// already has that name. Returns the fd, or -1 with *error set ("PATH: File exists").
int create_new_file(const std::string& path, std::string* error);

// create_new_file as a stdio stream ("w"); null with *error set.
std::FILE* fopen_new(const std::string& path, std::string* error);

// `content` as the whole of `path`: written to a fresh temporary in the same folder, flushed
// to disk, then renamed onto `path`. Whatever was at `path` (a file, a symlink, a FIFO) is
// replaced, never written through; a directory there is an error. On error nothing at
// `path` changed and the temporary is removed. nullopt on success.
std::optional<std::string> replace_file(const std::string& path, std::string_view content);

// An open regular file for reading and its size.
struct RegularFile {
  int fd = -1;
  std::size_t size = 0;
};

// Whether a symlink named by the path's last component is followed: kRefuse for files in a
// folder from someone else, kFollow for a file the user named on the command line (it must
// still be a regular file).
enum class Links { kRefuse, kFollow };

// Opens `path` for reading if it is a regular file (not a symlink, FIFO, device or
// directory) of at most `max_bytes`. The fd is blocking again when returned; the caller
// closes it. nullopt with *error set otherwise ("PATH: not a regular file (a FIFO)",
// "PATH: 5000000 bytes, more than the 4096 allowed").
std::optional<RegularFile> open_regular_file(const std::string& path, std::size_t max_bytes,
                                             std::string* error, Links links = Links::kRefuse);

// The whole of a regular file of at most `max_bytes` (open_regular_file, then read; a file
// that grows past the cap while read is refused too). nullopt with *error set.
std::optional<std::string> read_regular_file(const std::string& path, std::size_t max_bytes,
                                             std::string* error, Links links = Links::kRefuse);

// A plain file name: not empty, no '/', not "." or "..", no control characters.
bool is_plain_file_name(std::string_view name);

// Makes `dir` (and its parents) for files this program writes, or accepts it if it is an
// existing, empty, real directory (not a symlink). An existing non-empty directory, or
// anything else at that name, is refused: nothing there is overwritten. nullopt on success.
std::optional<std::string> make_empty_dir(const std::string& dir);

}  // namespace c3::app
