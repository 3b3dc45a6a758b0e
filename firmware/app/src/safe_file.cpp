#include "c3/app/safe_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

namespace c3::app {
namespace {

std::string errno_text(const std::string& path, int err) {
  return path + ": " + std::strerror(err);
}

const char* kind_of(mode_t m) {
  if (S_ISLNK(m)) {
    return "a symlink";
  }
  if (S_ISFIFO(m)) {
    return "a FIFO";
  }
  if (S_ISCHR(m) || S_ISBLK(m)) {
    return "a device";
  }
  if (S_ISDIR(m)) {
    return "a directory";
  }
  if (S_ISSOCK(m)) {
    return "a socket";
  }
  return "not a plain file";
}

// Writes all of `data`; false with errno set.
bool write_all(int fd, std::string_view data) {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) {
        continue;
      }
      return false;
    }
    data.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

// `dir` without trailing slashes ("a/b/" -> "a/b"): a trailing slash would make lstat
// follow a symlink named by the last component.
std::string without_trailing_slashes(std::string dir) {
  while (dir.size() > 1 && dir.back() == '/') {
    dir.pop_back();
  }
  return dir;
}

}  // namespace

int create_new_file(const std::string& path, std::string* error) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    *error = err == EEXIST ? path + ": already exists (not overwritten)" : errno_text(path, err);
  }
  return fd;
}

std::FILE* fopen_new(const std::string& path, std::string* error) {
  const int fd = create_new_file(path, error);
  if (fd < 0) {
    return nullptr;
  }
  std::FILE* f = ::fdopen(fd, "w");
  if (f == nullptr) {
    *error = errno_text(path, errno);
    ::close(fd);
  }
  return f;
}

std::optional<std::string> replace_file(const std::string& path, std::string_view content) {
  std::string tmp = path + ".tmp-XXXXXX";
  const int fd = ::mkostemp(tmp.data(), O_CLOEXEC);
  if (fd < 0) {
    return errno_text(path, errno);
  }
  // mkostemp makes the file 0600; the reports are for whoever may read the folder.
  bool ok = ::fchmod(fd, 0644) == 0 && write_all(fd, content) && ::fsync(fd) == 0;
  int err = ok ? 0 : errno;
  if (::close(fd) != 0 && ok) {
    ok = false;
    err = errno;
  }
  if (ok && ::rename(tmp.c_str(), path.c_str()) != 0) {
    ok = false;
    err = errno;
  }
  if (!ok) {
    ::unlink(tmp.c_str());
    return errno_text(path, err);
  }
  return std::nullopt;
}

std::optional<RegularFile> open_regular_file(const std::string& path, std::size_t max_bytes,
                                             std::string* error, Links links) {
  const int fd = ::open(
      path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | (links == Links::kRefuse ? O_NOFOLLOW : 0));
  if (fd < 0) {
    const int err = errno;
    // O_NOFOLLOW on a symlink: ELOOP, which would read as "too many levels of links".
    *error = err == ELOOP && links == Links::kRefuse ? path + ": a symlink (not followed)"
                                                     : errno_text(path, err);
    return std::nullopt;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    *error = errno_text(path, errno);
    ::close(fd);
    return std::nullopt;
  }
  if (!S_ISREG(st.st_mode)) {
    *error = path + ": not a regular file (" + kind_of(st.st_mode) + ")";
    ::close(fd);
    return std::nullopt;
  }
  if (st.st_size < 0 || static_cast<std::uintmax_t>(st.st_size) > max_bytes) {
    *error = path + ": " + std::to_string(st.st_size) + " bytes, more than the " +
             std::to_string(max_bytes) + " allowed";
    ::close(fd);
    return std::nullopt;
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
    *error = errno_text(path, errno);
    ::close(fd);
    return std::nullopt;
  }
  return RegularFile{fd, static_cast<std::size_t>(st.st_size)};
}

std::optional<std::string> read_regular_file(const std::string& path, std::size_t max_bytes,
                                             std::string* error, Links links) {
  const std::optional<RegularFile> f = open_regular_file(path, max_bytes, error, links);
  if (!f) {
    return std::nullopt;
  }
  std::string out;
  out.reserve(f->size);
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(f->fd, buf, sizeof(buf));
    if (n < 0 && errno == EINTR) {
      continue;
    }
    if (n < 0) {
      *error = errno_text(path, errno);
      ::close(f->fd);
      return std::nullopt;
    }
    if (n == 0) {
      break;
    }
    out.append(buf, static_cast<std::size_t>(n));
    if (out.size() > max_bytes) {
      *error = path + ": grew past the " + std::to_string(max_bytes) + " bytes allowed";
      ::close(f->fd);
      return std::nullopt;
    }
  }
  ::close(f->fd);
  return out;
}

bool is_plain_file_name(std::string_view name) {
  if (name.empty() || name == "." || name == "..") {
    return false;
  }
  for (const char c : name) {
    if (c == '/' || static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      return false;
    }
  }
  return true;
}

std::optional<std::string> make_empty_dir(const std::string& dir_in) {
  const std::string dir = without_trailing_slashes(dir_in);
  struct stat st {};
  if (::lstat(dir.c_str(), &st) != 0) {
    if (errno != ENOENT) {
      return errno_text(dir, errno);
    }
    const std::filesystem::path parent = std::filesystem::path(dir).parent_path();
    std::error_code ec;
    if (!parent.empty()) {
      std::filesystem::create_directories(parent, ec);
      if (ec) {
        return dir + ": cannot make " + parent.string() + ": " + ec.message();
      }
    }
    if (::mkdir(dir.c_str(), 0755) == 0) {
      return std::nullopt;
    }
    if (errno != EEXIST || ::lstat(dir.c_str(), &st) != 0) {
      return errno_text(dir, errno);
    }
  }
  if (!S_ISDIR(st.st_mode)) {
    return dir + ": exists and is " + kind_of(st.st_mode) + ", not a directory";
  }
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    return errno_text(dir, errno);
  }
  std::string first;
  while (const dirent* e = ::readdir(d)) {
    const std::string_view n(e->d_name);
    if (n != "." && n != "..") {
      first = n;
      break;
    }
  }
  ::closedir(d);
  if (!first.empty()) {
    return dir + ": exists and is not empty (it holds " + first +
           "): nothing there is overwritten; name a new folder";
  }
  return std::nullopt;
}

}  // namespace c3::app
