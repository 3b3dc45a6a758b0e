// The controller state machine (ARCHITECTURE.md, seed Fig. 3.1 extended):
//
//   ServoOff --servo on, drives report on--> Standby --engaged hand target--> Teleop
//   Teleop --no engaged hand / input stale / soft-limit stop request / servo off /
//            enabling switch released or door open--> Stopping
//   Stopping --all arms at rest--> Standby (or ServoOff when servo off was asked)
//   Standby --servo off, at rest (a move-home stops first)--> ServoOff
//   any --e-stop (command or input) / safety I/O fault / drive or bus fault / slip budget /
//         supervisor fault--> Fault
//   Fault --reset (and the bus reports no fault, the safety inputs are healthy)--> ServoOff
//
// next_state() is a pure function of the state and this tick's inputs, so the table can
// be tested row by row; Controller::rt_step (step_state, enter) performs the entry actions.
// RT safety: noexcept, no allocation.
#pragma once

#include <cstdint>

#include "c3/rt/supervisor.hpp"
#include "c3/rt/types.hpp"

namespace c3::rt {

struct StateInputs {
  bool servo_on_requested = false;   // latched servo-on request (until served or refused)
  bool servo_off_requested = false;  // latched servo-off request
  bool reset_requested = false;
  bool estop = false;
  FaultReason io_fault = FaultReason::kNone;  // the safety inputs' fault (e-stop input, ...)
  bool guard_stop = false;  // enabling switch released or door open: category 2 stop
  bool powered = false;     // every configured arm reports PowerState::kOn
  bool unpowered = false;   // every arm reports PowerState::kOff
  bool bus_fault = false;   // a fatal BusFault bit or PowerState::kFault
  bool slip_budget_exceeded = false;
  FaultReason supervisor_fault = FaultReason::kNone;
  bool feedback_error = false;  // watchdog / following error
  bool stop_request = false;    // supervisor soft prediction or hard brake
  bool engaged = false;         // at least one arm has a valid target of the current epoch
  bool stale = false;           // no target for longer than the staleness limit (Teleop)
  bool at_rest = false;         // every commanded joint velocity is zero
};

struct Transition {
  State next = State::kServoOff;
  FaultReason fault = FaultReason::kNone;  // set when next == kFault (why)
};

Transition next_state(State s, const StateInputs& in) noexcept;

}  // namespace c3::rt
