#include "c3/app/control_channel.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <sstream>

namespace c3::app {
namespace {

constexpr std::size_t kMaxLine = 4096;

bool fill_addr(const std::string& path, sockaddr_un& addr) {
  std::memset(&addr, 0, sizeof(addr));
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof(addr.sun_path)) {
    return false;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return true;
}

std::string errno_text(const char* what) {
  return std::string(what) + ": " + std::strerror(errno);
}

}  // namespace

std::string default_control_socket() {
  if (const char* env = std::getenv("C3_CONTROL_SOCKET"); env != nullptr && *env != '\0') {
    return env;
  }
  if (geteuid() == 0) {
    return "/run/c3-teleop.sock";
  }
  if (const char* xdg = std::getenv("XDG_RUNTIME_DIR"); xdg != nullptr && *xdg != '\0') {
    return std::string(xdg) + "/c3-teleop.sock";
  }
  return "/tmp/c3-teleop-" + std::to_string(geteuid()) + ".sock";
}

std::vector<std::string> split_words(const std::string& line) {
  std::vector<std::string> words;
  std::istringstream is(line);
  std::string w;
  while (is >> w) {
    words.push_back(w);
  }
  return words;
}

ControlServer::ControlServer(std::string path, Handler handler)
    : path_(std::move(path)), handler_(std::move(handler)) {}

ControlServer::~ControlServer() {
  stop();
}

std::optional<std::string> ControlServer::start() {
  sockaddr_un addr{};
  if (!fill_addr(path_, addr)) {
    return "socket path too long: " + path_;
  }
  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) {
    return errno_text("socket");
  }
  ::unlink(path_.c_str());                // a stale socket from a previous run
  const mode_t old_mask = ::umask(0177);  // the socket is created 0600
  const int rc = ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  ::umask(old_mask);
  if (rc != 0) {
    std::string e = errno_text(("bind " + path_).c_str());
    ::close(listen_fd_);
    listen_fd_ = -1;
    return e;
  }
  if (::listen(listen_fd_, 8) != 0 || ::pipe2(wake_fd_, O_CLOEXEC) != 0) {
    std::string e = errno_text("listen");
    ::close(listen_fd_);
    listen_fd_ = -1;
    return e;
  }
  running_ = true;
  thread_ = std::thread([this] { run(); });
  return std::nullopt;
}

void ControlServer::stop() {
  if (!running_.exchange(false)) {
    return;
  }
  const char b = 'x';
  [[maybe_unused]] auto n = ::write(wake_fd_[1], &b, 1);
  if (thread_.joinable()) {
    thread_.join();
  }
  ::close(listen_fd_);
  ::close(wake_fd_[0]);
  ::close(wake_fd_[1]);
  listen_fd_ = -1;
  ::unlink(path_.c_str());
}

void ControlServer::run() {
  while (running_) {
    pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_fd_[0], POLLIN, 0}};
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) {
        continue;
      }
      return;
    }
    if ((fds[1].revents & POLLIN) != 0) {
      return;
    }
    if ((fds[0].revents & POLLIN) != 0) {
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd >= 0) {
        serve(fd);
        ::close(fd);
      }
    }
  }
}

void ControlServer::serve(int fd) {
  // One line, read with a deadline so a silent client cannot hold the channel.
  std::string line;
  char buf[512];
  while (line.size() < kMaxLine && line.find('\n') == std::string::npos) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 1000) <= 0) {
      break;
    }
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n <= 0) {
      break;
    }
    line.append(buf, static_cast<std::size_t>(n));
  }
  nlohmann::json reply;
  const auto nl = line.find('\n');
  if (nl == std::string::npos && line.size() >= kMaxLine) {
    reply = {{"ok", false}, {"error", "command line too long"}};
  } else {
    const auto words = split_words(line.substr(0, nl));
    if (words.empty()) {
      reply = {{"ok", false}, {"error", "empty command"}};
    } else {
      try {
        reply = handler_(words);
      } catch (const std::exception& e) {
        reply = {{"ok", false}, {"error", e.what()}};
      }
    }
  }
  const std::string out = reply.dump() + "\n";
  std::size_t off = 0;
  while (off < out.size()) {
    const ssize_t n = ::send(fd, out.data() + off, out.size() - off, MSG_NOSIGNAL);
    if (n <= 0) {
      return;
    }
    off += static_cast<std::size_t>(n);
  }
}

ControlReply control_request(const std::string& path, const std::string& line, int timeout_ms) {
  sockaddr_un addr{};
  if (!fill_addr(path, addr)) {
    return {std::nullopt, "socket path too long: " + path};
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    return {std::nullopt, errno_text("socket")};
  }
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    std::string e = errno_text(("connect " + path).c_str());
    ::close(fd);
    return {std::nullopt, e + " (is c3-teleop running?)"};
  }
  const std::string out = line + "\n";
  if (::send(fd, out.data(), out.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(out.size())) {
    std::string e = errno_text("send");
    ::close(fd);
    return {std::nullopt, e};
  }
  std::string in;
  char buf[4096];
  while (in.find('\n') == std::string::npos) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) {
      ::close(fd);
      return {std::nullopt, "no reply within " + std::to_string(timeout_ms) + " ms"};
    }
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n <= 0) {
      break;
    }
    in.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  try {
    return {nlohmann::json::parse(in.substr(0, in.find('\n'))), ""};
  } catch (const std::exception& e) {
    return {std::nullopt, std::string("malformed reply: ") + e.what()};
  }
}

}  // namespace c3::app
