#include "c3/comms/hand_frame.hpp"

namespace c3::comms {

const char* to_string(cfg::Hand h) noexcept {
  return h == cfg::Hand::kLeft ? "left" : "right";
}

}  // namespace c3::comms
