#include "valves.h"

#include <math.h>

#include <sim_avr.h>

#include "m2560.h"
#include "valve_pins.h"

namespace hil {

namespace {

static_assert(board::kBellows == kBellows, "valve_pins.h and the harness agree on the bellows");
using board::kExhaustPin;
using board::kInflatePin;
using board::kVacuumPin;

struct PinMap {
  int arduino;
  uint16_t port, ddr;
  uint8_t bit;
  int timer;    // -1: no compare output
  int channel;  // 0 A, 1 B, 2 C
};

// Arduino's variants/mega/pins_arduino.h (port, bit, timer compare output) for the Mega's PWM
// pins and the exhaust pins of valve_pins.h.
constexpr PinMap kPins[] = {
    {2, PORTE, DDRE, 4, 3, 1},   {3, PORTE, DDRE, 5, 3, 2},   {4, PORTG, DDRG, 5, 0, 1},
    {5, PORTE, DDRE, 3, 3, 0},   {6, PORTH, DDRH, 3, 4, 0},   {7, PORTH, DDRH, 4, 4, 1},
    {8, PORTH, DDRH, 5, 4, 2},   {9, PORTH, DDRH, 6, 2, 1},   {10, PORTB, DDRB, 4, 2, 0},
    {11, PORTB, DDRB, 5, 1, 0},  {12, PORTB, DDRB, 6, 1, 1},  {13, PORTB, DDRB, 7, 0, 0},
    {44, PORTL, DDRL, 5, 5, 2},  {45, PORTL, DDRL, 4, 5, 1},  {46, PORTL, DDRL, 3, 5, 0},
    {22, PORTA, DDRA, 0, -1, 0}, {24, PORTA, DDRA, 2, -1, 0}, {26, PORTA, DDRA, 4, -1, 0},
    {28, PORTA, DDRA, 6, -1, 0}, {30, PORTC, DDRC, 7, -1, 0},
};

struct TimerRegs {
  uint16_t tccra, tccrb;
  uint16_t ocr[3];  // low byte (16-bit timers) or the register (8-bit); 0: no such channel
  uint16_t icr;     // 0 on 8-bit timers
  bool wide;
};

constexpr TimerRegs kTimers[6] = {
    {TCCR0A, TCCR0B, {OCR0A, OCR0B, 0}, 0, false},
    {TCCR1A, TCCR1B, {OCR1AL, OCR1BL, OCR1CL}, ICR1L, true},
    {TCCR2A, TCCR2B, {OCR2A, OCR2B, 0}, 0, false},
    {TCCR3A, TCCR3B, {OCR3AL, OCR3BL, OCR3CL}, ICR3L, true},
    {TCCR4A, TCCR4B, {OCR4AL, OCR4BL, OCR4CL}, ICR4L, true},
    {TCCR5A, TCCR5B, {OCR5AL, OCR5BL, OCR5CL}, ICR5L, true},
};

enum class Wave { kNone, kFast, kPhase };

struct Mode {
  Wave wave;
  int top;  // -1: not a PWM mode
};

int reg16(const avr_t* avr, uint16_t low) { return avr->data[low] | (avr->data[low + 1] << 8); }

// The waveform generation mode (datasheet tables 16-8 and 17-2) and its TOP.
Mode waveform(const avr_t* avr, const TimerRegs& t) {
  const int a = avr->data[t.tccra] & 0x03;
  const int b = (avr->data[t.tccrb] >> 3) & (t.wide ? 0x03 : 0x01);
  const int wgm = a | (b << 2);
  const int ocra = t.wide ? reg16(avr, t.ocr[0]) : avr->data[t.ocr[0]];
  const int icr = t.wide ? reg16(avr, t.icr) : 0;
  if (!t.wide) {
    switch (wgm) {
      case 1: return {Wave::kPhase, 0xFF};
      case 3: return {Wave::kFast, 0xFF};
      case 5: return {Wave::kPhase, ocra};
      case 7: return {Wave::kFast, ocra};
      default: return {Wave::kNone, -1};
    }
  }
  switch (wgm) {
    case 1: return {Wave::kPhase, 0xFF};
    case 2: return {Wave::kPhase, 0x1FF};
    case 3: return {Wave::kPhase, 0x3FF};
    case 5: return {Wave::kFast, 0xFF};
    case 6: return {Wave::kFast, 0x1FF};
    case 7: return {Wave::kFast, 0x3FF};
    case 8: case 10: return {Wave::kPhase, icr};
    case 9: case 11: return {Wave::kPhase, ocra};
    case 14: return {Wave::kFast, icr};
    case 15: return {Wave::kFast, ocra};
    default: return {Wave::kNone, -1};
  }
}

const PinMap* find_pin(int arduino) {
  for (const PinMap& p : kPins) {
    if (p.arduino == arduino) return &p;
  }
  return nullptr;
}

}  // namespace

ValvePins::ValvePins(avr_t* avr, const Events& events, bool log_pins)
    : avr_(avr), events_(events), log_pins_(log_pins) {}

// Non-inverting (COM 2) fast PWM is high for OCR+1 of TOP+1 timer counts (always high at
// OCR = TOP), phase-correct PWM for OCR of TOP; inverting (COM 3) is the complement.
PinDrive ValvePins::read_pin(int arduino_pin) const {
  const PinMap& p = *find_pin(arduino_pin);
  PinDrive d;
  const bool output = (avr_->data[p.ddr] >> p.bit) & 1;
  const bool level = (avr_->data[p.port] >> p.bit) & 1;
  if (!output) return d;  // input: the driver's pull-down
  d.how = "port";
  d.duty = level ? 1.0 : 0.0;
  if (p.timer < 0) return d;
  const TimerRegs& t = kTimers[p.timer];
  const int com = (avr_->data[t.tccra] >> (6 - 2 * p.channel)) & 0x03;
  const bool running = (avr_->data[t.tccrb] & 0x07) != 0;
  if (com == 0) return d;
  const Mode m = waveform(avr_, t);
  if (com == 1 || m.wave == Wave::kNone || !running || m.top <= 0) {
    d.how = "compare";  // a non-PWM compare output: not something the sketch does
    return d;
  }
  d.ocr = t.wide ? reg16(avr_, t.ocr[p.channel]) : avr_->data[t.ocr[p.channel]];
  d.top = m.top;
  double high = 0.0;
  if (m.wave == Wave::kFast) {
    d.how = "fast";
    high = d.ocr >= m.top ? 1.0 : (d.ocr + 1.0) / (m.top + 1.0);
  } else {
    d.how = "phase";
    high = d.ocr >= m.top ? 1.0 : static_cast<double>(d.ocr) / m.top;
  }
  d.duty = com == 2 ? high : 1.0 - high;
  return d;
}

void ValvePins::log_change(const char* valve, int bellow, int pin, const PinDrive& now,
                           PinDrive* last) {
  const bool changed = first_ || now.duty != last->duty || now.ocr != last->ocr ||
                       now.how != last->how;
  *last = now;
  if (!changed || !log_pins_) return;
  events_.emitf("pin", bellow, lround(now.duty * 10000.0),
                "valve=%s pin=%d duty=%.6f ocr=%d top=%d drive=%s", valve, pin, now.duty, now.ocr,
                now.top, now.how);
}

void ValvePins::sample() {
  for (int i = 0; i < kBellows; ++i) {
    log_change("inflate", i, kInflatePin[i], read_pin(kInflatePin[i]), &inflate_[i]);
    log_change("vacuum", i, kVacuumPin[i], read_pin(kVacuumPin[i]), &vacuum_[i]);
    log_change("exhaust", i, kExhaustPin[i], read_pin(kExhaustPin[i]), &exhaust_[i]);
  }
  first_ = false;
  bool conflict = false;
  for (int i = 0; i < kBellows; ++i) {
    conflict |= exhaust_open(i) && (inflate(i) > 0.0 || vacuum(i) > 0.0);
  }
  if (conflict && !conflict_) events_.emit("valve_conflict", kNoBellow, 0);
  conflict_ = conflict;
  const bool v = vented();
  if (v != vented_) events_.emit(v ? "valves_vented" : "valves_driven", kNoBellow, 0);
  vented_ = v;
}

bool ValvePins::vented() const {
  for (int i = 0; i < kBellows; ++i) {
    if (inflate(i) > 0.0 || vacuum(i) > 0.0 || !exhaust_open(i)) return false;
  }
  return true;
}

double ValvePins::command_pa(int i, double pressure_min_pa, double pressure_max_pa,
                             double chamber_pa) const {
  if (exhaust_open(i)) return 0.0;
  if (inflate(i) == 0.0 && vacuum(i) == 0.0) return chamber_pa;
  return inflate(i) * pressure_max_pa + vacuum(i) * pressure_min_pa;
}

}  // namespace hil
