#include "frames.h"

#include <stdio.h>
#include <string.h>

namespace hil {

namespace {

uint32_t u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
int16_t i16(const uint8_t* p) { return static_cast<int16_t>(p[0] | (p[1] << 8)); }
float f32(const uint8_t* p) {
  const uint32_t bits = u32(p);
  float v;
  memcpy(&v, &bits, sizeof v);
  return v;
}

const char* type_name(uint8_t type) {
  switch (type) {
    case antrum::kHelloRequest: return "HELLO_REQUEST";
    case antrum::kCommand: return "COMMAND";
    case antrum::kHeartbeat: return "HEARTBEAT";
    case antrum::kVent: return "VENT";
    default: return "OTHER";
  }
}

// HELLO payload (PROTOCOL.md): 22 fixed bytes, then 18 per bellow.
bool parse_hello(const antrum::FrameView& f, BoardCalibration* cal) {
  const uint8_t* p = f.payload;
  if (f.payload_len < antrum::kHelloFixedSize) return false;
  const int n = p[4];
  if (n < 1 || n > antrum::kMaxBellows ||
      f.payload_len != antrum::kHelloFixedSize + antrum::kHelloPerBellowSize * n) {
    return false;
  }
  cal->n_bellows = n;
  cal->stream_hz = p[6] | (p[7] << 8);
  cal->pressure_min_pa = static_cast<int32_t>(u32(p + 10));
  cal->pressure_max_pa = static_cast<int32_t>(u32(p + 14));
  for (int i = 0; i < n; ++i) {
    const uint8_t* b = p + antrum::kHelloFixedSize + antrum::kHelloPerBellowSize * i;
    cal->disp_m_per_count[i] = f32(b);
    cal->disp_offset[i] = i16(b + 4);
    cal->force_n_per_count[i] = f32(b + 6);
    cal->force_offset[i] = i16(b + 10);
  }
  cal->known = true;
  return true;
}

}  // namespace

FrameSnooper::FrameSnooper(Side side, const Events& events, BoardCalibration* cal,
                           double* first_hello_s)
    : side_(side), events_(events), cal_(cal), first_hello_s_(first_hello_s) {}

void FrameSnooper::feed(uint8_t byte) {
  if (byte != 0x00) {
    if (len_ < sizeof buf_) buf_[len_++] = byte;
    else overflow_ = true;
    return;
  }
  if (overflow_ || len_ > 0) on_frame();
  len_ = 0;
  overflow_ = false;
}

void FrameSnooper::on_frame() {
  uint8_t scratch[antrum::kMaxWireFrame];
  antrum::FrameView f;
  if (overflow_ || !antrum::parse_frame(buf_, len_, scratch, sizeof scratch, &f)) {
    ++counts_.bad;
    if (side_ == Side::kFromHost) events_.emit("host_frame_bad", kNoBellow, counts_.bad);
    else events_.emit("device_frame_bad", kNoBellow, counts_.bad);
    return;
  }
  ++counts_.ok;
  if (side_ == Side::kFromDevice) on_device_frame(f);
  else on_host_frame(f);
}

void FrameSnooper::on_device_frame(const antrum::FrameView& f) {
  if (f.type == antrum::kSensors) {
    ++counts_.sensors;
  } else if (f.type == antrum::kHello) {
    ++counts_.hellos;
    const bool ok = parse_hello(f, cal_);
    if (*first_hello_s_ < 0.0) *first_hello_s_ = events_.clock().t_s();
    events_.emitf("device_hello", kNoBellow, ok ? cal_->stream_hz : -1, "seq=%u", f.seq);
  } else if (f.type == antrum::kFault && f.payload_len == 6) {
    ++counts_.faults;
    events_.emitf("device_fault", f.payload[1], f.payload[0], "fault_value=%ld seq=%u",
                  static_cast<long>(static_cast<int32_t>(u32(f.payload + 2))), f.seq);
  }
}

void FrameSnooper::on_host_frame(const antrum::FrameView& f) {
  char extra[128];
  int n = snprintf(extra, sizeof extra, "type=%s seq=%u", type_name(f.type), f.seq);
  if (f.type == antrum::kCommand && f.payload_len >= 1) {
    n += snprintf(extra + n, sizeof extra - n, " counts=");
    for (size_t i = 0; i < f.payload[0] && 1 + 2 * i + 2 <= f.payload_len; ++i) {
      n += snprintf(extra + n, sizeof extra - n, "%s%d", i ? "," : "",
                    i16(f.payload + 1 + 2 * i));
    }
  }
  events_.emit("host_frame", kNoBellow, f.type, extra);
}

}  // namespace hil
