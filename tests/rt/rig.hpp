// Test rig: a Controller on a MockBus or SimBus, simulated time, synthetic hand frames.
#pragma once

#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "c3/hal/mock_bus.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/controller.hpp"
#include "c3/test/alloc_guard.hpp"

#include "plant.hpp"

namespace c3::rt::test_rig {

struct Hands {
  bool left = true;
  bool right = true;
  c3::Vec3 left_mm{-80.0, 220.0, 0.0};
  c3::Vec3 right_mm{80.0, 220.0, 0.0};
  c3::Vec3 vel_mm_s{};
  std::int32_t left_id = 1;
  std::int32_t right_id = 2;
  float left_grab = 0.0F;  // grab strengths, 0 open .. 1 fist
  float right_grab = 0.0F;
};

struct Rig : Plant {
  explicit Rig(bool sim = false, ControllerConfig c = default_controller_config())
      : Plant(sim), cfg(c), ctl(std::make_unique<Controller>(cfg, *bus)) {}
  Rig(const hal::SimBusConfig& sc, ControllerConfig c)
      : Plant(sc), cfg(c), ctl(std::make_unique<Controller>(cfg, *bus)) {}

  void tick(const TickTiming& t = {}) {
    {
      c3::test::NoAllocGuard g;
      ctl->rt_step(now, t);
    }
    now += cfg.period_ns;
  }

  comms::HandFrame frame(const Hands& h) {
    comms::HandFrame f;
    f.timestamp_ns = now;
    f.sequence = ++seq;
    f.hands[0].present = h.left;
    f.hands[0].tracking_id = h.left_id;
    f.hands[0].palm_position_mm = h.left_mm;
    f.hands[0].palm_velocity_mm_s = h.vel_mm_s;
    f.hands[0].confidence = 1.0F;
    f.hands[0].grab_strength = h.left_grab;
    f.hands[1].present = h.right;
    f.hands[1].tracking_id = h.right_id;
    f.hands[1].palm_position_mm = h.right_mm;
    f.hands[1].palm_velocity_mm_s = h.vel_mm_s;
    f.hands[1].confidence = 1.0F;
    f.hands[1].grab_strength = h.right_grab;
    return f;
  }

  void deliver(const Hands& h) {
    const comms::HandFrame f = frame(h);
    c3::test::NoAllocGuard g;
    ctl->ik_process(f, now);
  }

  // Runs `ms` of simulated time with a frame every frame_ns (hands or none).
  void run_ms(double ms, const Hands* h, std::int64_t frame_ns = 10'000'000) {
    const std::int64_t end = now + static_cast<std::int64_t>(ms * 1e6);
    while (now < end) {
      if (h != nullptr && now >= next_frame_ns) {
        deliver(*h);
        next_frame_ns = now + frame_ns;
      }
      tick();
    }
  }

  // Ticks until the state is s (or max_ticks); returns ticks taken, -1 if never.
  int ticks_until(State s, int max_ticks, const Hands* h = nullptr,
                  std::int64_t frame_ns = 10'000'000) {
    for (int i = 0; i < max_ticks; ++i) {
      if (ctl->state() == s)
        return i;
      if (h != nullptr && now >= next_frame_ns) {
        deliver(*h);
        next_frame_ns = now + frame_ns;
      }
      tick();
    }
    return ctl->state() == s ? max_ticks : -1;
  }

  void to_teleop() {
    ASSERT_EQ(ctl->servo_on(), CommandStatus::kOk);
    ASSERT_GE(ticks_until(State::kStandby, 1000), 0);
    Hands h;
    ASSERT_GE(ticks_until(State::kTeleop, 2000, &h), 0);
  }

  ControllerConfig cfg;
  std::unique_ptr<Controller> ctl;
  std::int64_t now = 1'000'000'000;
  std::int64_t next_frame_ns = 0;
  std::uint64_t seq = 0;
};

// Submits command k for `arms` and ticks once: the RT task's verdict on it.
inline CommandOutcome decided(Rig& r, CommandKind k, std::uint8_t arms = kArmsBoth) {
  const CommandTicket t = r.ctl->submit(k, arms);
  EXPECT_EQ(t.status, CommandStatus::kOk);
  r.tick();
  CommandOutcome o;
  EXPECT_TRUE(r.ctl->outcome(t.id, o));
  return o;
}

// Drains the RT event ring: the events of kind k, in order (the others are dropped).
inline std::vector<Event> events(Rig& r, EventKind k) {
  std::vector<Event> out;
  Event e;
  while (r.ctl->rt_events().try_pop(e)) {
    if (e.kind == k) {
      out.push_back(e);
    }
  }
  return out;
}

}  // namespace c3::rt::test_rig
