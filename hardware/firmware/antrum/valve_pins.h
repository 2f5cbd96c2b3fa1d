// The valve outputs of the board, one definition for the sketch (board.h) and the HIL harness
// (hil/valves.cpp). No Arduino headers. Arduino Mega pin numbers.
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

}  // namespace board
