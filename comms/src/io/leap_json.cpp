#include "c3/comms/leap_json.hpp"

#include <limits>
#include <nlohmann/json.hpp>

namespace c3::comms {

namespace {

using nlohmann::json;

// Reads a 3-vector of numbers.
ParseStatus get_vec3(const json& obj, const char* key, Vec3& out) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    return ParseStatus::kMissingField;
  }
  if (!it->is_array() || it->size() != 3) {
    return ParseStatus::kWrongType;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const json& v = (*it)[i];
    if (!v.is_number()) {
      return ParseStatus::kWrongType;
    }
    out[i] = v.get<double>();
  }
  return ParseStatus::kOk;
}

// Optional number: absent leaves out unchanged.
ParseStatus get_opt_number(const json& obj, const char* key, double& out) {
  const auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) {
    return ParseStatus::kOk;
  }
  if (!it->is_number()) {
    return ParseStatus::kWrongType;
  }
  out = it->get<double>();
  return ParseStatus::kOk;
}

// Integer (JSON integer, or a float with an integral value: some services print ids so).
ParseStatus get_int64(const json& v, std::int64_t& out) {
  if (v.is_number_integer()) {
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
        return ParseStatus::kOutOfRange;
      }
      out = static_cast<std::int64_t>(u);
    } else {
      out = v.get<std::int64_t>();
    }
    return ParseStatus::kOk;
  }
  if (v.is_number_float()) {
    const double d = v.get<double>();
    // 2^63 exactly is not representable as int64; the bounds are strict.
    if (!(d >= -9.2233720368547748e18 && d < 9.2233720368547748e18) ||
        d != static_cast<double>(static_cast<std::int64_t>(d))) {
      return ParseStatus::kOutOfRange;
    }
    out = static_cast<std::int64_t>(d);
    return ParseStatus::kOk;
  }
  return ParseStatus::kWrongType;
}

ParseStatus get_required_int64(const json& obj, const char* key, std::int64_t& out) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    return ParseStatus::kMissingField;
  }
  return get_int64(*it, out);
}

ParseStatus parse_hand(const json& h, CandidateHand& out) {
  if (!h.is_object()) {
    return ParseStatus::kWrongType;
  }
  std::int64_t id = 0;
  ParseStatus s = get_required_int64(h, "id", id);
  if (s != ParseStatus::kOk) {
    return s;
  }
  if (id < std::numeric_limits<std::int32_t>::min() ||
      id > std::numeric_limits<std::int32_t>::max()) {
    return ParseStatus::kOutOfRange;
  }
  out.tracking_id = static_cast<std::int32_t>(id);
  // Protocols before v6 have no hand type: the validator infers it.
  const auto t = h.find("type");
  if (t == h.end() || t->is_null()) {
    out.type = HandType::kUntyped;
  } else if (!t->is_string()) {
    return ParseStatus::kWrongType;
  } else {
    const auto& ts = t->get_ref<const std::string&>();
    out.type =
        ts == "left" ? HandType::kLeft : (ts == "right" ? HandType::kRight : HandType::kUnknown);
  }
  if ((s = get_vec3(h, "palmPosition", out.palm_position_mm)) != ParseStatus::kOk ||
      (s = get_vec3(h, "palmVelocity", out.palm_velocity_mm_s)) != ParseStatus::kOk ||
      (s = get_vec3(h, "palmNormal", out.palm_normal)) != ParseStatus::kOk ||
      (s = get_vec3(h, "direction", out.direction)) != ParseStatus::kOk) {
    return s;
  }
  out.grab_strength = 0.0;
  out.pinch_strength = 0.0;
  out.confidence = 1.0;
  if ((s = get_opt_number(h, "grabStrength", out.grab_strength)) != ParseStatus::kOk ||
      (s = get_opt_number(h, "pinchStrength", out.pinch_strength)) != ParseStatus::kOk ||
      (s = get_opt_number(h, "confidence", out.confidence)) != ParseStatus::kOk) {
    return s;
  }
  out.extended_fingers = -1;
  return ParseStatus::kOk;
}

ParseStatus parse_frame(const json& j, FrameCandidate& out) {
  out = FrameCandidate{};
  ParseStatus s = get_required_int64(j, "id", out.source_frame_id);
  if (s != ParseStatus::kOk) {
    return s;
  }
  if ((s = get_required_int64(j, "timestamp", out.source_timestamp_us)) != ParseStatus::kOk) {
    return s;
  }
  const auto hands = j.find("hands");
  if (hands == j.end()) {
    return ParseStatus::kMissingField;
  }
  if (!hands->is_array()) {
    return ParseStatus::kWrongType;
  }
  if (hands->size() > out.hands.size()) {
    return ParseStatus::kTooManyHands;
  }
  for (std::size_t i = 0; i < hands->size(); ++i) {
    if ((s = parse_hand((*hands)[i], out.hands[i])) != ParseStatus::kOk) {
      return s;
    }
  }
  out.hand_count = static_cast<std::uint8_t>(hands->size());

  // Optional pointables: count the extended fingers of each hand.
  const auto pts = j.find("pointables");
  if (pts == j.end() || pts->is_null()) {
    return ParseStatus::kOk;
  }
  if (!pts->is_array()) {
    return ParseStatus::kWrongType;
  }
  for (std::size_t i = 0; i < out.hand_count; ++i) {
    out.hands[i].extended_fingers = 0;
  }
  for (const json& p : *pts) {
    if (!p.is_object()) {
      return ParseStatus::kWrongType;
    }
    const auto tool = p.find("tool");
    if (tool != p.end() && tool->is_boolean() && tool->get<bool>()) {
      continue;  // a pen or stick, not a finger
    }
    const auto ext = p.find("extended");
    const auto hid = p.find("handId");
    if (ext == p.end() || hid == p.end()) {
      continue;  // services before 2.0 have no "extended": the count stays 0
    }
    if (!ext->is_boolean()) {
      return ParseStatus::kWrongType;
    }
    std::int64_t hand_id = 0;
    if ((s = get_int64(*hid, hand_id)) != ParseStatus::kOk) {
      return s;
    }
    if (!ext->get<bool>()) {
      continue;
    }
    for (std::size_t i = 0; i < out.hand_count; ++i) {
      if (out.hands[i].tracking_id == hand_id) {
        // Counted without a cap: more than 5 is the validator's to reject.
        if (out.hands[i].extended_fingers < std::numeric_limits<std::int32_t>::max()) {
          ++out.hands[i].extended_fingers;
        }
        break;
      }
    }
  }
  return ParseStatus::kOk;
}

ParseStatus parse_impl(std::string_view text, ParsedMessage& out) {
  const json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    return ParseStatus::kNotJson;
  }
  if (!j.is_object()) {
    return ParseStatus::kNotObject;
  }
  if (j.contains("hands") || (j.contains("timestamp") && j.contains("id"))) {
    out.kind = MessageKind::kFrame;
    return parse_frame(j, out.frame);
  }
  const auto ver = j.find("version");
  if (ver != j.end()) {
    out.kind = MessageKind::kVersion;
    ParseStatus s = get_int64(*ver, out.version);
    if (s != ParseStatus::kOk) {
      return s;
    }
    out.service_version.clear();
    const auto sv = j.find("serviceVersion");
    if (sv != j.end()) {
      if (!sv->is_string()) {
        return ParseStatus::kWrongType;
      }
      out.service_version = sv->get<std::string>();
    }
    return ParseStatus::kOk;
  }
  out.kind = j.contains("event") ? MessageKind::kEvent : MessageKind::kOther;
  return ParseStatus::kOk;
}

}  // namespace

const char* to_string(ParseStatus s) noexcept {
  switch (s) {
    case ParseStatus::kOk: return "ok";
    case ParseStatus::kTooLarge: return "too_large";
    case ParseStatus::kNotJson: return "not_json";
    case ParseStatus::kNotObject: return "not_object";
    case ParseStatus::kMissingField: return "missing_field";
    case ParseStatus::kWrongType: return "wrong_type";
    case ParseStatus::kOutOfRange: return "out_of_range";
    case ParseStatus::kTooManyHands: return "too_many_hands";
    case ParseStatus::kCount: break;
  }
  return "unknown";
}

ParseStatus parse_leap_message(std::string_view text, ParsedMessage& out,
                               std::size_t max_bytes) noexcept {
  if (text.size() > max_bytes) {
    return ParseStatus::kTooLarge;
  }
  try {
    return parse_impl(text, out);
  } catch (const std::exception&) {
    // Type checks above keep nlohmann from throwing; this is for bad_alloc and friends.
    return ParseStatus::kNotJson;
  }
}

}  // namespace c3::comms
