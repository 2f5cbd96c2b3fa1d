// The valve outputs of the board, one definition for the sketch (board.h) and the HIL harness
// (hil/valves.cpp), and the emulator's board valves. No Arduino headers. Arduino Mega pin numbers.
//
// Every inflate and vacuum valve is on a compare output of a 16-bit timer (Timers 1, 3, 4, 5),
// run in fast PWM with TOP = ICRn = kValvePwmSteps - 1 at clk/8: 16 MHz / (8 x 4000) = 500 Hz
// in 4000 steps, 37.5 Pa a step at 150 kPa. analogWrite's 8 bits were 588 Pa a step (about
// 0.2 mm of travel), which the HIL showed to matter against the controller's tracking, and
// pins 4, 9 and 10 are on the 8-bit Timers 0 and 2, so the map moved off them. (Fast PWM, not
// phase-correct: simavr 1.6 models no phase-correct mode on these timers, and in it they ran
// the simulation at half speed.)
#pragma once
#include <stdint.h>

namespace board {

constexpr uint8_t kBellows = 5;
constexpr uint8_t kInflatePin[kBellows] = {2, 3, 5, 6, 7};     // OC3B OC3C OC3A OC4A OC4B
constexpr uint8_t kVacuumPin[kBellows] = {8, 11, 12, 44, 45};  // OC4C OC1A OC1B OC5C OC5B
constexpr uint8_t kExhaustPin[kBellows] = {22, 24, 26, 28, 30};  // HIGH: open to atmosphere
constexpr uint16_t kValvePwmSteps = 4000;

// The duty map of PwmValves (board.h), in whole steps of kValvePwmSteps: a set-point of pa
// pascals opens the inflate valve by pa / pressure_max (pa > 0) or the vacuum valve by
// pa / pressure_min (pa < 0), rounded to the nearest step. Also the emulator's --board-valves.
struct ValveSteps {
  uint16_t inflate;
  uint16_t vacuum;
};

inline uint16_t to_steps(float fraction) {  // already within 0..1: the core clamps set-points
  return static_cast<uint16_t>(static_cast<float>(kValvePwmSteps) * fraction + 0.5f);
}

inline ValveSteps valve_steps(float pa, float pressure_min_pa, float pressure_max_pa) {
  const float up = pa > 0 ? pa / pressure_max_pa : 0.0f;
  const float down = pa < 0 ? pa / pressure_min_pa : 0.0f;
  return {to_steps(up), to_steps(down)};
}

}  // namespace board
