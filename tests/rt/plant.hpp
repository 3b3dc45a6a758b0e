// The bus a test or benchmark controller runs on: a MockBus or a SimBus standing at the
// home pose, opened. Shared by the test rig (rig.hpp) and the RT benchmarks (no gtest here).
#pragma once

#include <array>
#include <memory>

#include "c3/hal/mock_bus.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/controller.hpp"

namespace c3::rt::test_rig {

// Both arms at default_home_q().
inline std::array<double, kin::kJoints> home_all() {
  std::array<double, kin::kJoints> q{};
  const JointVec h = default_home_q();
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    q[k] = h[k % kin::kJointsPerArm];
  }
  return q;
}

struct Plant {
  // sim: a SimBus whose drives enable after enable_delay_s; otherwise a MockBus.
  explicit Plant(bool sim, double enable_delay_s = 0.002) {
    if (sim) {
      hal::SimBusConfig sc;
      sc.initial_q = home_all();
      sc.enable_delay_s = enable_delay_s;
      simbus = std::make_unique<hal::SimBus>(sc);
      bus = simbus.get();
    } else {
      mock = std::make_unique<hal::MockBus>();
      mock->set_positions(home_all());
      bus = mock.get();
    }
    opened = bus->open();
  }

  // A SimBus of this config (its start pose and timing as given).
  explicit Plant(const hal::SimBusConfig& sc)
      : simbus(std::make_unique<hal::SimBus>(sc)), bus(simbus.get()), opened(bus->open()) {}

  std::unique_ptr<hal::MockBus> mock;
  std::unique_ptr<hal::SimBus> simbus;
  hal::ServoBus* bus = nullptr;
  hal::BusStatus opened = hal::BusStatus::kOk;  // what open() returned
};

}  // namespace c3::rt::test_rig
