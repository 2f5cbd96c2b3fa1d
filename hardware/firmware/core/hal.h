// What the firmware core needs from the board, injected so the same core runs on an Arduino
// (antrum.ino) and on a host (the pty emulator). No Arduino headers here.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "protocol.h"

namespace antrum {

// Raw sensor counts of one sample, as the board reads them (calibration turns them into SI).
struct SensorSample {
  int16_t disp[kMaxBellows];
  int16_t force[kMaxBellows];
  int16_t pressure[kMaxBellows];
};

// Interfaces are never deleted through a base pointer, hence protected non-virtual destructors.
class Clock {
 public:
  virtual uint32_t micros() = 0;  // free-running microseconds, wraps at 2^32

 protected:
  ~Clock() = default;
};

class SerialPort {
 public:
  virtual size_t writable() = 0;                             // bytes that fit without blocking
  virtual void write(const uint8_t* data, size_t len) = 0;  // may block on a real UART

 protected:
  ~SerialPort() = default;
};

class SensorBus {
 public:
  // Fills every bellow's counts; returns -1 on success, else the index of a bellow that failed.
  virtual int read(SensorSample* out) = 0;

 protected:
  ~SensorBus() = default;
};

class Valves {
 public:
  virtual void set_pressure(uint8_t bellow, int16_t counts) = 0;  // already clamped
  virtual void vent_all() = 0;  // every bellow to atmosphere, now

 protected:
  ~Valves() = default;
};

// Optional observer of what the core decides (the emulator logs it; the sketch passes nullptr).
class EventSink {
 public:
  virtual void on_event(const char* name, uint8_t bellow, int32_t value) = 0;

 protected:
  ~EventSink() = default;
};

}  // namespace antrum
