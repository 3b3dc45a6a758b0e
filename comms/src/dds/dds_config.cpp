#include "c3/comms/dds_config.hpp"

namespace c3::comms {

namespace {

bool token_char(char c, bool first) noexcept {
  const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
  return first ? alpha : alpha || (c >= '0' && c <= '9');
}

// "tok[/tok...]" with ROS 2's token rules.
bool valid_tokens(std::string_view s) noexcept {
  if (s.empty() || s.back() == '/' || s.find("__") != std::string_view::npos) {
    return false;
  }
  bool first = true;
  for (const char c : s) {
    if (c == '/') {
      if (first) {
        return false;  // empty token ("//")
      }
      first = true;
      continue;
    }
    if (!token_char(c, first)) {
      return false;
    }
    first = false;
  }
  return true;
}

}  // namespace

bool valid_ros_namespace(std::string_view ns) noexcept {
  return ns.empty() || (ns.front() == '/' && valid_tokens(ns.substr(1)));
}

bool valid_ros_topic(std::string_view name) noexcept {
  return valid_tokens(!name.empty() && name.front() == '/' ? name.substr(1) : name);
}

std::string dds_topic_name(std::string_view ns, std::string_view name) {
  if (!name.empty() && name.front() == '/') {
    return "rt" + std::string(name);
  }
  return "rt" + std::string(ns) + "/" + std::string(name);
}

ConfigError DdsConfig::validate() const {
  if (ConfigError e = params::check_ranges(kDdsParams, *this); !e.ok()) {
    return e;
  }
  if (!valid_ros_namespace(ros_namespace)) {
    return ConfigError::bad(params::key(kDdsParams, "dds.namespace"),
                            "\"" + ros_namespace +
                                "\" is not a ROS namespace: \"\" or /NAME[/NAME...], each NAME "
                                "[A-Za-z_][A-Za-z0-9_]* without \"__\"");
  }
  if (state_qos != "default" && state_qos != "sensor_data") {
    return ConfigError::bad(params::key(kDdsParams, "dds.state_qos"),
                            "\"" + state_qos + "\": default or sensor_data");
  }
  if (input_frame_id.empty() || input_frame_id.size() > 128) {
    return ConfigError::bad(params::key(kDdsParams, "dds.input_frame_id"), "1 to 128 characters");
  }
  if (!(input_hand_timeout_s > input_pair_wait_s)) {
    return ConfigError::bad(params::key(kDdsParams, "dds.input_hand_timeout_ms"),
                            "must exceed dds.input_pair_wait_ms");
  }
  return ConfigError::none();
}

}  // namespace c3::comms
