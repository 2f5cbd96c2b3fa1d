// Timing marks of the sketch's debug build (-DANTRUM_HIL_PROBES, see build_avr.sh's
// ANTRUM_DEFINES): each is one write of its number to GPIOR0, a free I/O register (one `out`,
// one cycle), which the hardware-in-the-loop harness (hil/probes.cpp) stamps with the CPU
// cycle to measure the board's budget. The production build (make firmware-avr) has none.
// No Arduino headers: the host-built harness includes this too.
#pragma once

enum HilProbe : unsigned char {
  kProbeLoop = 1,         // loop() begins
  kProbeSweepBegin = 2,   // MuxSensors::read() begins (mux + two sensors, five channels)
  kProbeSweepEnd = 3,     // ... and returns
  kProbeFrameEnd = 4,     // a 0x00 frame delimiter goes into Device::on_bytes()
  kProbeCommandDone = 5,  // the core has applied a COMMAND (its "command" event)
  kProbeWriteBegin = 6,   // UsbSerial::write() begins (the frame is encoded by then)
  kProbeWriteEnd = 7,     // ... and returns (the bytes are in Serial's buffer)
};
