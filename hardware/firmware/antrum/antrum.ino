// Antrum bellows firmware for an Arduino Mega 2560 (5 bellows; the Mega for its PWM pins).
//
// Board wiring, per bellow i (0..4), behind channel i of a TCA9548A I2C multiplexer:
//   proximity sensor  VCNL4040 at 0x60 (PS_DATA, 16 bit)   -> displacement counts
//   force sensor      load-cell amplifier into an ADS1115 at 0x48 (continuous, 860 SPS)
// and three valves: inflate (PWM, from the pressure regulator), vacuum (PWM, from the vacuum
// regulator) and exhaust (on/off, to atmosphere).
//
// Everything that matters for safety or the protocol lives in the portable core
// (hardware/firmware/core, Arduino library "AntrumCore": hardware/PROTOCOL.md). This file only
// binds it to the board (board.h). Build (one line):
//   arduino-cli compile --fqbn arduino:avr:mega --library hardware/firmware/core
//                       hardware/firmware/antrum
#include "board.h"

// Straight after any reset (power-on, the hardware watchdog, brown-out), before the C runtime
// initialises RAM and constructs the board's objects: vent, rather than leave the valve pins
// floating through start-up. A watchdog reset leaves the watchdog running at its shortest
// period (16 ms) until MCUSR's WDRF is cleared, so clear it and stop the watchdog first: setup()
// restarts it. (The pattern of avr-libc's <avr/wdt.h> documentation.)
void vent_at_reset() __attribute__((naked, used, section(".init3")));
void vent_at_reset() {
  MCUSR = 0;
  wdt_disable();
  board::vent_pins();
}

void setup() {
  using namespace board;
  vent_pins();
  start_valve_pwm();
  valves.begin();
  device.begin();  // vented before anything else
  wdt_enable(kHardwareWatchdog);
  Serial.begin(115200);
  // A frame the host was receiving when the board reset ends here, instead of swallowing the
  // first frame after the reset (the host skips the empty chunk, as the firmware does).
  Serial.write(static_cast<uint8_t>(0x00));
  Wire.begin();
  Wire.setClock(400000);
  Wire.setWireTimeout(3000, true);  // a stuck bus fails a read (FAULT SENSOR), never hangs
  sensors.begin();  // a sensor that is missing shows up as FAULT SENSOR on the first sample
}

void loop() {
  using namespace board;
  ANTRUM_PROBE(kProbeLoop);
  wdt_reset();
  while (Serial.available() > 0) {
    const uint8_t b = static_cast<uint8_t>(Serial.read());
    if (b == 0x00) ANTRUM_PROBE(kProbeFrameEnd);
    device.on_bytes(&b, 1);
  }
  device.tick();
}
