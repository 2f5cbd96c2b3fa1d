#include "device.h"

namespace antrum {

namespace {

// Reasons a host frame is rejected (the value of the emulator's "bad_frame" event).
constexpr int32_t kBadCobsCrc = 1;
constexpr int32_t kBadVersion = 2;
constexpr int32_t kBadLength = 3;
constexpr int32_t kBadNoSession = 4;
constexpr int32_t kBadOverflow = 5;
constexpr int32_t kBadType = 6;

constexpr uint32_t kBadFrameReportUs = 1000000;  // at most one BAD_FRAME fault a second

int16_t to_counts(float pa, float per_count) {
  const float c = pa / per_count;
  if (c > 32767.0f) return 32767;
  if (c < -32768.0f) return -32768;
  return static_cast<int16_t>(c);
}

}  // namespace

Device::Device(const DeviceConfig& cfg, Clock& clock, SerialPort& port, SensorBus& sensors,
               Valves& valves, EventSink* events)
    : cfg_(cfg),
      clock_(clock),
      port_(port),
      sensors_(sensors),
      valves_(valves),
      events_(events),
      period_us_(1000000u / (cfg.stream_hz > 0 ? cfg.stream_hz : 1)),
      watchdog_us_(static_cast<uint32_t>(cfg.watchdog_ms) * 1000u),
      cmd_min_(to_counts(static_cast<float>(cfg.pressure_min_pa), cfg.command_pa_per_count)),
      cmd_max_(to_counts(static_cast<float>(cfg.pressure_max_pa), cfg.command_pa_per_count)) {
  if (cfg_.n_bellows > kMaxBellows) cfg_.n_bellows = kMaxBellows;
}

void Device::begin() { vent("vent_boot"); }

void Device::emit(const char* name, uint8_t bellow, int32_t value) {
  if (events_ != nullptr) events_->on_event(name, bellow, value);
}

void Device::vent(const char* why) {
  valves_.vent_all();
  active_ = false;
  emit(why, kNoBellow, 0);
}

void Device::on_bytes(const uint8_t* data, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    const uint8_t b = data[i];
    if (b == 0x00) {
      if (rx_overflow_) {
        reject(kBadOverflow);
      } else if (rx_len_ > 0) {
        on_chunk();
      }
      rx_len_ = 0;
      rx_overflow_ = false;
    } else if (rx_len_ < sizeof rx_) {
      rx_[rx_len_++] = b;
    } else {
      rx_overflow_ = true;
    }
  }
}

void Device::reject(int32_t reason) {
  ++bad_frames_;
  emit("bad_frame", kNoBellow, reason);
}

void Device::on_chunk() {
  uint8_t scratch[kMaxHostFrame];
  FrameView f;
  if (!parse_frame(rx_, rx_len_, scratch, sizeof scratch, &f)) return reject(kBadCobsCrc);
  // HELLO_REQUEST is answered whatever its version, so a host can name both versions.
  if (f.type == kHelloRequest) {
    if (f.payload_len != 0) return reject(kBadLength);
    vent("vent_hello");
    session_ = true;
    for (uint8_t i = 0; i < kMaxBellows; ++i) over_force_[i] = false;
    send_hello();
    next_sample_us_ = clock_.micros();
    last_bad_report_us_ = next_sample_us_;
    return;
  }
  if (f.version != cfg_.protocol_version) return reject(kBadVersion);
  if (!session_) return reject(kBadNoSession);
  handle_frame(f);
}

void Device::handle_frame(const FrameView& f) {
  switch (f.type) {
    case kCommand:
      return handle_command(f);
    case kHeartbeat:
      if (f.payload_len != 0) return reject(kBadLength);
      return feed();
    case kVent:
      if (f.payload_len != 0) return reject(kBadLength);
      return vent("vent_host");
    default:
      return reject(kBadType);
  }
}

void Device::handle_command(const FrameView& f) {
  Reader r(f.payload, f.payload_len);
  const uint8_t n = r.u8();
  if (n != cfg_.n_bellows || f.payload_len != 1u + 2u * n) return reject(kBadLength);
  int clamped_bellow = -1;
  int16_t clamped_value = 0;
  for (uint8_t i = 0; i < n; ++i) {
    int16_t c = r.i16();
    if (c < cmd_min_ || c > cmd_max_) {
      if (clamped_bellow < 0) {
        clamped_bellow = i;
        clamped_value = c;
      }
      c = c < cmd_min_ ? cmd_min_ : cmd_max_;
    }
    valves_.set_pressure(i, c);
  }
  active_ = true;
  fault_latched_ = false;
  feed();
  emit("command", n, 0);
  if (clamped_bellow >= 0) {
    emit("clamped", static_cast<uint8_t>(clamped_bellow), clamped_value);
    send_fault(kFaultPressureClamped, static_cast<uint8_t>(clamped_bellow), clamped_value);
  }
}

void Device::send(uint8_t type, const uint8_t* payload, size_t len, bool optional) {
  uint8_t wire[kMaxWireFrame];
  const size_t n =
      encode_frame(cfg_.protocol_version, type, seq_, payload, len, wire, sizeof wire);
  if (n == 0) return;
  // An optional frame (SENSORS) waits for room rather than stall the safety loop.
  if (optional && port_.writable() < n) return;
  port_.write(wire, n);
  ++seq_;
  if (type == kSensors) next_sample_us_ += period_us_;
}

void Device::send_hello() {
  uint8_t p[kMaxPayload];
  Writer w(p, sizeof p);
  for (uint8_t v : cfg_.firmware_version) w.u8(v);
  w.u8(cfg_.protocol_version);
  w.u8(cfg_.n_bellows);
  w.u8(cfg_.has_pressure ? kFlagPressure : 0);
  w.u16(cfg_.stream_hz);
  w.u16(cfg_.watchdog_ms);
  w.i32(cfg_.pressure_min_pa);
  w.i32(cfg_.pressure_max_pa);
  w.f32(cfg_.command_pa_per_count);
  for (uint8_t i = 0; i < cfg_.n_bellows; ++i) {
    const BellowCalibration& c = cfg_.cal[i];
    w.f32(c.disp_m_per_count);
    w.i16(c.disp_offset);
    w.f32(c.force_n_per_count);
    w.i16(c.force_offset);
    w.f32(c.pressure_pa_per_count);
    w.i16(c.pressure_offset);
  }
  if (w.ok) send(kHello, p, w.len, false);
}

void Device::send_fault(uint8_t code, uint8_t bellow, int32_t value) {
  uint8_t p[6];
  Writer w(p, sizeof p);
  w.u8(code);
  w.u8(bellow);
  w.i32(value);
  emit("fault", bellow, code);
  send(kFault, p, w.len, false);
}

void Device::tick() {
  const uint32_t now = clock_.micros();
  check_watchdog(now);
  if (!session_) return;
  stream(now);
  report_bad_frames(now);
}

void Device::check_watchdog(uint32_t now) {
  const uint32_t age_us = now - last_feed_us_;
  if (!active_ || age_us <= watchdog_us_) return;
  vent("vent_watchdog");
  fault_latched_ = true;
  if (session_) send_fault(kFaultWatchdog, kNoBellow, static_cast<int32_t>(age_us / 1000u));
}

void Device::stream(uint32_t now) {
  if (static_cast<int32_t>(now - next_sample_us_) < 0) return;
  // More than a period behind (line full, host away): restart the schedule from now.
  if (static_cast<int32_t>(now - next_sample_us_) > static_cast<int32_t>(period_us_)) {
    next_sample_us_ = now;
  }
  SensorSample s;
  const int failed = sensors_.read(&s);
  if (failed >= 0) {
    // Every failed sweep vents, as every sample over the force limit does: a host that keeps
    // commanding cannot drive the valves blind for longer than one period. One FAULT a failure.
    if (active_) vent("vent_sensor");
    fault_latched_ = true;
    if (sensor_failed_ != failed) send_fault(kFaultSensor, static_cast<uint8_t>(failed), 0);
    sensor_failed_ = failed;
    next_sample_us_ += period_us_;
    return;
  }
  sensor_failed_ = -1;
  check_sample(s);
  uint8_t p[kMaxPayload];
  Writer w(p, sizeof p);
  w.u32(now);
  uint8_t flags = cfg_.has_pressure ? kFlagPressure : 0;
  if (!active_) flags |= kFlagVented;
  if (fault_latched_) flags |= kFlagFault;
  w.u8(flags);
  w.u8(cfg_.n_bellows);
  for (uint8_t i = 0; i < cfg_.n_bellows; ++i) {
    w.i16(s.disp[i]);
    w.i16(s.force[i]);
  }
  if (cfg_.has_pressure) {
    for (uint8_t i = 0; i < cfg_.n_bellows; ++i) w.i16(s.pressure[i]);
  }
  send(kSensors, p, w.len, true);
}

void Device::check_sample(const SensorSample& s) {
  for (uint8_t i = 0; i < cfg_.n_bellows; ++i) {
    const BellowCalibration& c = cfg_.cal[i];
    // int32_t: the difference of two int16 overflows the 16-bit int of an AVR.
    const int32_t net = static_cast<int32_t>(s.force[i]) - c.force_offset;
    const float force_n = static_cast<float>(net) * c.force_n_per_count;
    const bool over = force_n > cfg_.force_limit_n;
    if (over && active_) {
      vent("vent_force");
      fault_latched_ = true;
    }
    if (over && !over_force_[i]) send_fault(kFaultForceLimit, i, s.force[i]);
    over_force_[i] = over;
  }
}

void Device::report_bad_frames(uint32_t now) {
  if (bad_frames_ == reported_bad_frames_ || now - last_bad_report_us_ < kBadFrameReportUs) return;
  reported_bad_frames_ = bad_frames_;
  last_bad_report_us_ = now;
  send_fault(kFaultBadFrame, kNoBellow, static_cast<int32_t>(bad_frames_));
}

}  // namespace antrum
