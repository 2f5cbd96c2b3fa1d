// The firmware's brain: protocol, safety and watchdog. Board-independent (see hal.h).
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "protocol.h"

namespace antrum {

// counts -> SI as  si = (counts - offset) * per_count, per bellow and per quantity.
struct BellowCalibration {
  float disp_m_per_count;
  int16_t disp_offset;
  float force_n_per_count;
  int16_t force_offset;
  float pressure_pa_per_count;
  int16_t pressure_offset;
};

struct DeviceConfig {
  uint8_t firmware_version[3] = {1, 0, 0};
  uint8_t protocol_version = kProtocolVersion;
  uint8_t n_bellows = 5;
  bool has_pressure = true;
  uint16_t stream_hz = 200;
  uint16_t watchdog_ms = 250;
  int32_t pressure_min_pa = -80000;
  int32_t pressure_max_pa = 150000;
  float command_pa_per_count = 10.0f;
  float force_limit_n = 6.0f;
  BellowCalibration cal[kMaxBellows] = {};
};

// Largest host frame: COMMAND for kMaxBellows, COBS-encoded.
constexpr size_t kMaxHostFrame = cobs_max_encoded(kHeaderSize + 1 + 2 * kMaxBellows + kCrcSize);

class Device {
 public:
  Device(const DeviceConfig& cfg, Clock& clock, SerialPort& port, SensorBus& sensors,
         Valves& valves, EventSink* events = nullptr);

  void begin();                                 // call once at boot: vents
  void on_bytes(const uint8_t* data, size_t n);  // bytes received from the host
  void tick();                                  // call as often as possible (>= 1 kHz)

  bool vented() const { return !active_; }
  uint32_t bad_frames() const { return bad_frames_; }

 private:
  void on_chunk();
  void handle_frame(const FrameView& f);
  void handle_command(const FrameView& f);
  void vent(const char* why);
  void feed() { last_feed_us_ = clock_.micros(); }
  void reject(int32_t reason);
  void send(uint8_t type, const uint8_t* payload, size_t len, bool optional);
  void send_hello();
  void send_fault(uint8_t code, uint8_t bellow, int32_t value);
  void stream(uint32_t now);
  void check_watchdog(uint32_t now);
  void check_sample(const SensorSample& s);
  void report_bad_frames(uint32_t now);
  void emit(const char* name, uint8_t bellow, int32_t value);

  DeviceConfig cfg_;
  Clock& clock_;
  SerialPort& port_;
  SensorBus& sensors_;
  Valves& valves_;
  EventSink* events_;

  uint8_t rx_[kMaxHostFrame];
  size_t rx_len_ = 0;
  bool rx_overflow_ = false;
  uint16_t seq_ = 0;
  bool session_ = false;        // a host has sent HELLO_REQUEST
  bool active_ = false;         // set-points applied and the watchdog armed
  bool fault_latched_ = false;  // a fault vented the rig since the last COMMAND
  bool over_force_[kMaxBellows] = {};
  int sensor_failed_ = -1;
  uint32_t period_us_;
  uint32_t watchdog_us_;
  uint32_t next_sample_us_ = 0;
  uint32_t last_feed_us_ = 0;
  uint32_t last_bad_report_us_ = 0;
  uint32_t bad_frames_ = 0;
  uint32_t reported_bad_frames_ = 0;
  int16_t cmd_min_;
  int16_t cmd_max_;
};

}  // namespace antrum
