#include "c3/comms/hand_frame.hpp"

#include "c3/comms/frame_source.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms {

const char* to_string(kin::Hand h) noexcept {
  return h == kin::Hand::kLeft ? "left" : "right";
}

const char* to_string(WaitStatus s) noexcept {
  switch (s) {
    case WaitStatus::kOk: return "ok";
    case WaitStatus::kTimeout: return "timeout";
    case WaitStatus::kClosed: return "closed";
    case WaitStatus::kCorrupt: return "corrupt";
  }
  return "unknown";
}

}  // namespace c3::comms
