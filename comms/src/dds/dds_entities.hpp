// Cyclone DDS entities for the bridge and the DDS input: an owning handle, QoS from a ROS
// profile, and the participant with rmw_cyclonedds_cpp's conventions. Internal to c3_dds.
#pragma once

#include <dds/dds.h>

#include <string>

#include "c3/comms/dds_config.hpp"

namespace c3::comms::dds_detail {

// Deletes the entity (and its children) when it goes.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) noexcept : e_(e) {}
  ~Entity() { reset(); }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) {
      reset();
      e_ = o.e_;
      o.e_ = 0;
    }
    return *this;
  }
  void reset() noexcept {
    if (e_ > 0) {
      (void)dds_delete(e_);
    }
    e_ = 0;
  }
  [[nodiscard]] dds_entity_t get() const noexcept { return e_; }
  [[nodiscard]] bool ok() const noexcept { return e_ > 0; }

 private:
  dds_entity_t e_ = 0;
};

// Reliability, KEEP_LAST depth, volatile: as rmw_cyclonedds_cpp sets a ROS profile.
inline dds_qos_t* make_qos(const RosQos& q) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, q.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  return qos;
}

// A participant in `domain`, with the user data rmw_cyclonedds_cpp gives its own
// ("enclave=/;"), so ROS 2 tools list it as a ROS participant's peer.
inline Entity make_participant(std::int64_t domain, std::string* error) {
  dds_qos_t* qos = dds_create_qos();
  static constexpr char kUserData[] = "enclave=/;";
  dds_qset_userdata(qos, kUserData, sizeof(kUserData) - 1);
  const dds_entity_t p = dds_create_participant(static_cast<dds_domainid_t>(domain), qos, nullptr);
  dds_delete_qos(qos);
  if (p < 0) {
    if (error != nullptr) {
      *error = std::string("dds: cannot create a participant in domain ") + std::to_string(domain) +
               ": " + dds_strretcode(p);
    }
    return Entity{};
  }
  return Entity{p};
}

}  // namespace c3::comms::dds_detail
