#include "c3/app/control_channel.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <list>
#include <sstream>

namespace c3::app {
namespace {

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool is_estop_line(const std::string& line) {
  const auto w = split_words(line);
  return !w.empty() && w[0] == "estop";
}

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

// A reply as its line. Invalid UTF-8 (a client's bytes echoed in an error) becomes U+FFFD
// rather than an exception: the reply always goes out, and never as nlohmann's own text.
std::string reply_line(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

// A handler that threw: the operator gets what happened in the controller's words, the
// log gets the exception's text (a library's message is no answer to a command).
nlohmann::json internal_error(const std::string& line, const std::exception& e) {
  const auto w = split_words(line);
  const std::string cmd = w.empty() ? std::string() : w[0].substr(0, 32);
  std::fprintf(stderr, "c3 control: '%s' failed inside the controller: %s\n", cmd.c_str(),
               e.what());
  return {{"ok", false},
          {"reason", "internal_error"},
          {"error", "the controller could not handle '" + cmd +
                        "' (internal error, see its log); check `c3-ctl status`"}};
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

ControlServer::ControlServer(std::string path, Handler handler, ControlLimits limits)
    : path_(std::move(path)), handler_(std::move(handler)), limits_(limits) {}

ControlServer::~ControlServer() {
  stop();
}

std::optional<std::string> ControlServer::claim() {
  if (listen_fd_ >= 0) {
    return std::nullopt;
  }
  sockaddr_un addr{};
  if (!fill_addr(path_, addr)) {
    return "socket path too long: " + path_;
  }
  std::optional<std::string> e = take_lock();
  if (!e) {
    e = clear_path(addr);
  }
  if (!e) {
    e = bind_and_listen(addr);
  }
  if (e) {
    release();  // after the text was taken: release() may change errno
  }
  return e;
}

// 1. The lock: one controller per path. The loop re-checks that the locked file is still
// the one at the path (another process may unlink it in release() between our open()
// and flock()), which makes unlinking the lock file at exit safe.
std::optional<std::string> ControlServer::take_lock() {
  const std::string lock = lock_path();
  for (int attempt = 0;; ++attempt) {
    lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (lock_fd_ < 0) {
      return errno_text(("lock file " + lock).c_str());
    }
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      ::close(lock_fd_);
      lock_fd_ = -1;
      if (e == EWOULDBLOCK) {
        return "another controller is running on " + path_ + " (it holds " + lock +
               "); stop it first or use another --control-socket";
      }
      errno = e;
      return errno_text(("flock " + lock).c_str());
    }
    struct stat held {};
    struct stat at_path {};
    if (::fstat(lock_fd_, &held) == 0 && ::stat(lock.c_str(), &at_path) == 0 &&
        held.st_dev == at_path.st_dev && held.st_ino == at_path.st_ino) {
      return std::nullopt;
    }
    ::close(lock_fd_);
    lock_fd_ = -1;
    if (attempt >= 10) {
      return "lock file " + lock + " keeps changing under us";
    }
  }
}

// 2. What is at the path: nothing, a stale socket (unlink it), or anything else (refuse).
std::optional<std::string> ControlServer::clear_path(const sockaddr_un& addr) const {
  struct stat st {};
  if (::lstat(path_.c_str(), &st) != 0) {
    if (errno != ENOENT) {
      return errno_text(("lstat " + path_).c_str());
    }
    return std::nullopt;
  }
  if (!S_ISSOCK(st.st_mode)) {
    return path_ + " exists and is not a socket: refusing to replace it";
  }
  // A socket: is anyone listening? (A controller that does not take the lock, e.g. an
  // older version, still answers.) Non-blocking, so a full backlog reads as alive.
  const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (probe < 0) {
    return errno_text("socket");
  }
  const int rc = ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
  const int e = errno;
  ::close(probe);
  if (rc == 0 || e == EAGAIN || e == EINPROGRESS) {
    return "another process is listening on " + path_ + ": refusing to replace its socket";
  }
  if (e == ECONNREFUSED) {
    // Stale: a socket file nobody listens on. Unchecked: if it stays, bind() says why.
    ::unlink(path_.c_str());
  } else if (e != ENOENT) {
    errno = e;
    return errno_text(("probe " + path_).c_str());
  }
  return std::nullopt;
}

// 3. Bind (mode 0600) and listen; remembers the socket's inode for release().
std::optional<std::string> ControlServer::bind_and_listen(const sockaddr_un& addr) {
  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) {
    return errno_text("socket");
  }
  const mode_t old_mask = ::umask(0177);  // the socket is created 0600
  const int rc = ::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
  ::umask(old_mask);
  if (rc != 0) {
    return errno_text(("bind " + path_).c_str());
  }
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0) {
    sock_dev_ = st.st_dev;
    sock_ino_ = st.st_ino;
  }
  if (::listen(listen_fd_, SOMAXCONN) != 0 || ::pipe2(wake_fd_, O_CLOEXEC) != 0) {
    return errno_text("listen");
  }
  return std::nullopt;
}

void ControlServer::release() {
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    listen_fd_ = -1;
    // Only our own socket: never a file another process put there since.
    struct stat st {};
    if (sock_ino_ != 0 && ::lstat(path_.c_str(), &st) == 0 && st.st_dev == sock_dev_ &&
        st.st_ino == sock_ino_) {
      ::unlink(path_.c_str());
    }
    sock_ino_ = 0;
  }
  for (int& fd : wake_fd_) {
    if (fd >= 0) {
      ::close(fd);
      fd = -1;
    }
  }
  if (lock_fd_ >= 0) {
    // Unlinked while still held, then closed: see the re-check in claim().
    const std::string lock = lock_path();
    struct stat held {};
    struct stat at_path {};
    if (::fstat(lock_fd_, &held) == 0 && ::stat(lock.c_str(), &at_path) == 0 &&
        held.st_dev == at_path.st_dev && held.st_ino == at_path.st_ino) {
      ::unlink(lock.c_str());
    }
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
}

std::optional<std::string> ControlServer::start(Handler handler) {
  if (handler) {
    handler_ = std::move(handler);
  }
  if (!handler_) {
    return std::string("control server: no handler");
  }
  if (running_) {
    return std::nullopt;
  }
  if (auto e = claim()) {
    return e;
  }
  running_ = true;
  thread_ = std::thread([this] { run(); });
  return std::nullopt;
}

void ControlServer::stop() {
  if (running_.exchange(false)) {
    const char b = 'x';
    // Unchecked: one byte into our own empty pipe, opened by claim() before running_ was
    // set, cannot fail or block.
    [[maybe_unused]] auto n = ::write(wake_fd_[1], &b, 1);
    if (thread_.joinable()) {
      thread_.join();
    }
  }
  release();
}

namespace {

// One connection of the event loop. Everything is non-blocking; a connection moves
// kRead (collecting its line) -> kWait (deferred reply pending) -> kWrite -> closed.
struct Conn {
  enum class Phase : std::uint8_t { kRead, kWait, kWrite, kDone };
  int fd = -1;
  std::uint64_t seq = 0;
  Phase phase = Phase::kRead;
  std::int64_t deadline_ms = 0;  // kRead / kWrite: close when passed
  std::int64_t last_ms = 0;      // last activity: the idle measure for eviction
  std::string in;
  bool line_ready = false;
  std::string line;
  ControlResponse::Poll poll;
  std::int64_t wait_until_ms = 0;
  std::string out;
  std::size_t out_off = 0;
};

}  // namespace

// The server thread's poll() loop (ADR 0050). One pass of run() is its stages in this
// order, which is the e-stop guarantee: 1. read what arrived and act on e-stop lines,
// 2. accept (and read) new connections, again e-stops first, 3. the other complete lines,
// 4. deferred replies, 5. deadlines. Writes go out as soon as a reply exists (and on
// POLLOUT after a short write). Host code: allocates, and catches what the handler throws.
class ControlServer::EventLoop {
 public:
  explicit EventLoop(ControlServer& server)
      : s_(server), timeout_(server.limits_.client_timeout_ms) {}
  void run();

 private:
  using Phase = Conn::Phase;
  // The pass's stages.
  [[nodiscard]] bool wait_for_events();  // false: stop() woke the loop
  void serve_polled(std::int64_t now);
  void dispatch_ready(bool estop_only, std::int64_t now);
  void accept_some(std::int64_t now);
  void poll_deferred(std::int64_t now);
  void expire_deadlines(std::int64_t now);
  // Per connection.
  static void close_conn(Conn& c);
  void read_some(Conn& c, std::int64_t now);
  void dispatch(Conn& c, std::int64_t now);
  void reply(Conn& c, const nlohmann::json& j, std::int64_t now);
  void error_reply(Conn& c, const std::string& text, std::int64_t now);
  void try_send(Conn& c);
  void drop(Conn& c, const std::string& text, bool busy);
  // Room for a new connection.
  [[nodiscard]] bool evict_one();
  [[nodiscard]] std::size_t live() const;
  [[nodiscard]] int poll_timeout_ms(std::int64_t now) const;

  ControlServer& s_;
  const std::int64_t timeout_;
  bool poll_failing_ = false;  // the last poll() failed (said once on stderr)
  std::list<Conn> conns_;      // a list: Conn* in polled_ stay valid while accept appends
  std::uint64_t seq_ = 0;
  std::vector<pollfd> fds_;    // [0] wake pipe, [1] listener, then one per polled_ entry
  std::vector<Conn*> polled_;  // the connection behind fds_[i + 2]
};

void ControlServer::run() {
  EventLoop(*this).run();
}

void ControlServer::EventLoop::run() {
  while (s_.running_) {
    if (!wait_for_events()) {
      break;
    }
    std::int64_t now = now_ms();
    serve_polled(now);
    dispatch_ready(true, now);  // before accepting: nothing new can get ahead of an e-stop
    if ((fds_[1].revents & POLLIN) != 0) {
      accept_some(now);
      dispatch_ready(true, now);
    }
    dispatch_ready(false, now);
    now = now_ms();
    poll_deferred(now);
    expire_deadlines(now);
    conns_.remove_if([](const Conn& c) { return c.phase == Phase::kDone; });
  }
  // Clients still waiting see the end of the stream at once, not their own timeout.
  for (Conn& c : conns_) {
    close_conn(c);
  }
}

bool ControlServer::EventLoop::wait_for_events() {
  const std::int64_t now = now_ms();
  fds_.clear();
  polled_.clear();
  fds_.push_back({s_.wake_fd_[0], POLLIN, 0});
  fds_.push_back({s_.listen_fd_, POLLIN, 0});
  for (Conn& c : conns_) {
    short ev = 0;
    if (c.phase == Phase::kRead) {
      ev = POLLIN;
    } else if (c.phase == Phase::kWrite) {
      ev = POLLOUT;
    }
    if (ev != 0) {
      fds_.push_back({c.fd, ev, 0});
      polled_.push_back(&c);
    }
  }
  if (::poll(fds_.data(), fds_.size(), poll_timeout_ms(now)) < 0) {
    // The control socket carries the e-stop: never give it up. A failure (ENOMEM, or
    // EINVAL past RLIMIT_NOFILE) is said once per streak and retried every 10 ms; the
    // revents stay 0, so this pass serves only the deferred replies and the deadlines.
    const int err = errno;  // before fprintf, which may change it
    if (err == EINTR) {
      return true;
    }
    if (!poll_failing_) {
      std::fprintf(stderr, "c3 control channel: poll() failed: %s; retrying every 10 ms\n",
                   std::strerror(err));
      poll_failing_ = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return true;
  }
  if (poll_failing_) {
    std::fprintf(stderr, "c3 control channel: poll() works again\n");
    poll_failing_ = false;
  }
  return (fds_[0].revents & POLLIN) == 0;
}

// The nearest deadline; about every millisecond while a deferred reply is pending; -1
// (none) without connections.
int ControlServer::EventLoop::poll_timeout_ms(std::int64_t now) const {
  int wait_ms = -1;
  for (const Conn& c : conns_) {
    if (c.phase == Phase::kWait) {
      wait_ms = 1;
    } else {
      const auto left = static_cast<int>(std::max<std::int64_t>(0, c.deadline_ms - now));
      wait_ms = wait_ms < 0 ? left : std::min(wait_ms, left);
    }
  }
  return wait_ms;
}

void ControlServer::EventLoop::serve_polled(std::int64_t now) {
  for (std::size_t i = 0; i < polled_.size(); ++i) {
    Conn& c = *polled_[i];
    if (fds_[i + 2].revents == 0) {
      continue;
    }
    if (c.phase == Phase::kRead) {
      read_some(c, now);
    } else if (c.phase == Phase::kWrite) {
      try_send(c);
    }
  }
}

void ControlServer::EventLoop::dispatch_ready(bool estop_only, std::int64_t now) {
  for (Conn& c : conns_) {
    if (c.line_ready && c.phase == Phase::kRead && (!estop_only || is_estop_line(c.line))) {
      dispatch(c, now);
    }
  }
}

void ControlServer::EventLoop::accept_some(std::int64_t now) {
  const std::size_t max_clients = s_.limits_.max_clients;
  // Bounded per pass, so a connect flood cannot starve the lines already read.
  for (std::size_t i = 0; i < max_clients; ++i) {
    if (live() >= max_clients && !evict_one()) {
      return;  // everyone is waiting for a verdict: the backlog holds the rest
    }
    const int fd = ::accept4(s_.listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) {
        continue;
      }
      if ((errno == EMFILE || errno == ENFILE) && evict_one()) {
        continue;
      }
      return;  // EAGAIN: none left
    }
    Conn c;
    c.fd = fd;
    c.seq = ++seq_;
    c.deadline_ms = now + timeout_;
    c.last_ms = now;
    conns_.push_back(std::move(c));
    read_some(conns_.back(), now);  // c3-ctl has usually sent its line already
  }
}

void ControlServer::EventLoop::poll_deferred(std::int64_t now) {
  for (Conn& c : conns_) {
    if (c.phase != Phase::kWait) {
      continue;
    }
    const bool expired = now >= c.wait_until_ms;
    std::optional<nlohmann::json> j;
    try {
      j = c.poll(expired);
    } catch (const std::exception& e) {
      j = internal_error(c.line, e);
    }
    if (!j && expired) {
      j = nlohmann::json{{"ok", false}, {"error", "no reply from the handler in time"}};
    }
    if (j) {
      c.poll = nullptr;
      reply(c, *j, now);
    }
  }
}

void ControlServer::EventLoop::expire_deadlines(std::int64_t now) {
  for (Conn& c : conns_) {
    if ((c.phase == Phase::kRead || c.phase == Phase::kWrite) && now >= c.deadline_ms) {
      s_.timed_out_.fetch_add(1);
      drop(c, "no complete command line within " + std::to_string(timeout_) + " ms", false);
    }
  }
}

void ControlServer::EventLoop::close_conn(Conn& c) {
  if (c.fd >= 0) {
    ::close(c.fd);
    c.fd = -1;
  }
  c.phase = Phase::kDone;
}

void ControlServer::EventLoop::read_some(Conn& c, std::int64_t now) {
  const std::size_t max_line = s_.limits_.max_line;
  char buf[1024];
  while (c.phase == Phase::kRead && !c.line_ready) {
    const ssize_t n = ::recv(c.fd, buf, sizeof(buf), MSG_DONTWAIT);
    if (n > 0) {
      c.last_ms = now;
      const std::string_view chunk(buf, static_cast<std::size_t>(n));
      const auto nl = chunk.find('\n');
      c.in.append(chunk.substr(0, nl));
      if (c.in.size() > max_line) {
        error_reply(c, "command line too long (max " + std::to_string(max_line) + " bytes)", now);
        return;
      }
      if (nl != std::string_view::npos) {
        c.line = std::move(c.in);
        c.line_ready = true;
      }
      continue;
    }
    if (n == 0) {  // end of stream: what came is the line (a client without a newline)
      if (c.in.empty()) {
        close_conn(c);
      } else {
        c.line = std::move(c.in);
        c.line_ready = true;
      }
      return;
    }
    if (errno == EINTR) {
      continue;
    }
    if (errno != EAGAIN && errno != EWOULDBLOCK) {
      close_conn(c);
    }
    return;
  }
}

void ControlServer::EventLoop::dispatch(Conn& c, std::int64_t now) {
  c.line_ready = false;
  const auto words = split_words(c.line);
  if (words.empty()) {
    error_reply(c, "empty command", now);
    return;
  }
  try {
    ControlResponse r = s_.handler_(words);
    if (r.poll) {
      c.poll = std::move(r.poll);
      c.phase = Phase::kWait;
      c.wait_until_ms = now + std::max(0, r.wait_ms);
      if (auto j = c.poll(false)) {
        reply(c, *j, now);
      }
    } else {
      reply(c, r.reply, now);
    }
  } catch (const std::exception& e) {
    reply(c, internal_error(c.line, e), now);
  }
}

void ControlServer::EventLoop::reply(Conn& c, const nlohmann::json& j, std::int64_t now) {
  c.out = reply_line(j);
  c.out_off = 0;
  c.phase = Phase::kWrite;
  c.deadline_ms = now + timeout_;
  c.last_ms = now;
  try_send(c);
}

void ControlServer::EventLoop::error_reply(Conn& c, const std::string& text, std::int64_t now) {
  reply(c, nlohmann::json{{"ok", false}, {"error", text}}, now);
}

void ControlServer::EventLoop::try_send(Conn& c) {
  while (c.out_off < c.out.size()) {
    const ssize_t n = ::send(c.fd, c.out.data() + c.out_off, c.out.size() - c.out_off,
                             MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      c.out_off += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) {
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      return;  // the loop waits for POLLOUT until the deadline
    }
    break;
  }
  close_conn(c);
}

// Closing a connection that still owes a reply: a best-effort error line, never a wait.
void ControlServer::EventLoop::drop(Conn& c, const std::string& text, bool busy) {
  if (c.phase == Phase::kRead) {
    nlohmann::json j{{"ok", false}, {"error", text}};
    if (busy) {
      j["busy"] = true;  // nothing was done: the client may try again
    }
    const std::string out = reply_line(j);
    // Unchecked: the connection closes next whatever send() did; a client that did not
    // read in time gets nothing, as promised (no retry, no wait).
    [[maybe_unused]] auto n = ::send(c.fd, out.data(), out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  }
  close_conn(c);
}

// The longest-idle connection still reading; else one stuck not taking its reply.
// Connections waiting for the RT task's verdict are never dropped.
bool ControlServer::EventLoop::evict_one() {
  Conn* victim = nullptr;
  for (Phase p : {Phase::kRead, Phase::kWrite}) {
    for (Conn& c : conns_) {
      if (c.phase == p && !c.line_ready && (victim == nullptr || c.last_ms < victim->last_ms)) {
        victim = &c;
      }
    }
    if (victim != nullptr) {
      break;
    }
  }
  if (victim == nullptr) {
    return false;
  }
  drop(*victim,
       "closed: too many connections (" + std::to_string(s_.limits_.max_clients) +
           "); this one was idle longest",
       true);
  s_.evicted_.fetch_add(1);
  return true;
}

std::size_t ControlServer::EventLoop::live() const {
  return static_cast<std::size_t>(std::count_if(
      conns_.begin(), conns_.end(), [](const Conn& c) { return c.phase != Phase::kDone; }));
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
  // Bounds connect() (a full backlog blocks it) and send() by the same timeout.
  timeval tv{};
  tv.tv_sec = timeout_ms / 1000;
  tv.tv_usec = static_cast<suseconds_t>((timeout_ms % 1000) * 1000);
  // Unchecked: it fails only for a bad descriptor or timeval; callers pass a positive
  // timeout (c3-ctl refuses others), and without it connect() would only lose its bound.
  (void)::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    std::string e = errno_text(("connect " + path).c_str());
    ::close(fd);
    return {std::nullopt, e + " (is c3-teleop running?)"};
  }
  const std::string out = line + "\n";
  if (::send(fd, out.data(), out.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(out.size())) {
    std::string e = errno_text("send");
    ::close(fd);
    return {std::nullopt, e, true};  // part of it may have left
  }
  std::string in;
  char buf[4096];
  while (in.find('\n') == std::string::npos) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) {
      ::close(fd);
      return {std::nullopt, "no reply within " + std::to_string(timeout_ms) + " ms", true};
    }
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n <= 0) {
      break;
    }
    in.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  try {
    return {nlohmann::json::parse(in.substr(0, in.find('\n'))), "", true};
  } catch (const std::exception&) {
    // nlohmann's text names its own internals, not what the operator can act on.
    return {std::nullopt, "malformed reply from the controller: not one JSON line", true};
  }
}

}  // namespace c3::app
