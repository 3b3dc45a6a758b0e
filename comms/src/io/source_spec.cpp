#include "c3/comms/source_spec.hpp"

#include <charconv>

namespace c3::comms {

namespace {

constexpr const char* kSpecHelp =
    "expected leap, leap:ws://HOST[:PORT][/PATH], replay:FILE, shm:NAME, udp:[ADDR:]PORT or "
    "dds:TOPIC";

bool parse_port(std::string_view s, std::uint16_t& out) {
  unsigned v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc{} || p != s.data() + s.size() || v == 0 || v > 65535) {
    return false;
  }
  out = static_cast<std::uint16_t>(v);
  return true;
}

}  // namespace

const char* to_string(SourceKind k) noexcept {
  switch (k) {
    case SourceKind::kLeap: return "leap";
    case SourceKind::kReplay: return "replay";
    case SourceKind::kShm: return "shm";
    case SourceKind::kUdp: return "udp";
    case SourceKind::kDds: return "dds";
  }
  return "unknown";
}

ConfigError InputConfig::validate() const {
  for (ConfigError e : {validation.validate(), leap.validate(), replay.validate(), udp.validate(),
                        shm.validate()}) {
    if (!e.ok()) {
      return e;
    }
  }
  return ConfigError::none();
}

std::optional<SourceSpec> parse_source_spec(std::string_view spec, std::string* error) {
  auto fail = [&](const std::string& why) -> std::optional<SourceSpec> {
    if (error != nullptr) {
      *error = "input \"" + std::string(spec) + "\": " + why;
    }
    return std::nullopt;
  };
  SourceSpec s;
  s.text = std::string(spec);
  const auto colon = spec.find(':');
  const std::string_view kind = spec.substr(0, colon);
  const std::string_view arg =
      colon == std::string_view::npos ? std::string_view{} : spec.substr(colon + 1);
  if (kind == "leap") {
    s.kind = SourceKind::kLeap;
    s.url = colon == std::string_view::npos ? std::string(kDefaultLeapUrl) : std::string(arg);
    std::string err;
    if (!parse_ws_url(s.url, &err)) {
      return fail(err);
    }
    return s;
  }
  if (colon == std::string_view::npos) {
    return fail(kSpecHelp);
  }
  if (kind == "replay") {
    if (arg.empty()) {
      return fail("replay needs a file: replay:FILE");
    }
    s.kind = SourceKind::kReplay;
    s.path = std::string(arg);
    return s;
  }
  if (kind == "shm") {
    char obj[208];
    const std::string name(arg);
    if (!shm_object_name(name.c_str(), obj, sizeof(obj))) {
      return fail("shm name must be 1..200 characters of A-Z a-z 0-9 . _ -");
    }
    s.kind = SourceKind::kShm;
    s.shm_name = name;
    return s;
  }
  if (kind == "udp") {
    s.kind = SourceKind::kUdp;
    std::string_view port = arg;
    const auto last = arg.rfind(':');
    if (last != std::string_view::npos) {
      std::string_view addr = arg.substr(0, last);
      if (addr.size() >= 2 && addr.front() == '[' && addr.back() == ']') {
        addr = addr.substr(1, addr.size() - 2);
      }
      s.bind_address = std::string(addr);
      port = arg.substr(last + 1);
      if (s.bind_address.empty()) {
        return fail("empty bind address in udp:ADDR:PORT");
      }
    }
    if (!parse_port(port, s.port)) {
      return fail("udp port must be 1..65535");
    }
    return s;
  }
  if (kind == "dds") {
    if (arg.empty()) {
      return fail("dds needs a ROS topic: dds:TOPIC (poses on TOPIC/left and TOPIC/right)");
    }
    s.kind = SourceKind::kDds;
    s.topic = std::string(arg);
    return s;
  }
  return fail(kSpecHelp);
}

std::unique_ptr<InputSource> make_source(const SourceSpec& spec, const InputConfig& config,
                                         std::string* error) {
  InputConfig c = config;
  if (spec.kind == SourceKind::kLeap) {
    c.leap.url = spec.url;
  }
  if (spec.kind == SourceKind::kUdp && !spec.bind_address.empty()) {
    c.udp.bind_address = spec.bind_address;
  }
  if (const ConfigError bad = c.validate(); !bad.ok()) {
    if (error != nullptr) {
      *error = bad.message();
    }
    return nullptr;
  }
  switch (spec.kind) {
    case SourceKind::kLeap: return std::make_unique<LeapClientSource>(c.leap, c.validation);
    case SourceKind::kReplay:
      return std::make_unique<ReplaySource>(spec.path, c.replay, c.validation);
    case SourceKind::kShm: return std::make_unique<ShmSource>(spec.shm_name, c.shm, c.validation);
    case SourceKind::kUdp: return std::make_unique<UdpSource>(spec.port, c.udp, c.validation);
    case SourceKind::kDds:
      if (error != nullptr) {
        *error = "dds: inputs are built by make_dds_source (c3_dds)";
      }
      return nullptr;
  }
  return nullptr;
}

}  // namespace c3::comms
