#include "i2c_devices.h"

#include <math.h>

namespace hil {

namespace {

// Vishay's design guide: at PS_Duty 1/40 and PS_IT 1T a new PS_DATA every 5 ms; the period
// scales with the duty denominator (40, 80, 160, 320) and, the on-time being the integration
// time, with PS_IT (1T, 1.5T, 2T, 2.5T, 3T, 3.5T, 4T, 8T).
constexpr double kVcnlBasePeriodS = 5e-3;
constexpr double kVcnlIntegration[8] = {1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 8.0};
constexpr uint16_t kVcnlId = 0x0186;

// ADS1115 datasheet: PGA full scale (V) and data rate (samples/s) by their config fields.
constexpr double kAdsFullScaleV[8] = {6.144, 4.096, 2.048, 1.024, 0.512, 0.256, 0.256, 0.256};
constexpr double kAdsRate[8] = {8, 16, 32, 64, 128, 250, 475, 860};
constexpr uint16_t kAdsOs = 0x8000;      // single-shot start (write) / not converting (read)
constexpr uint16_t kAdsModeSingle = 0x0100;

}  // namespace

bool Tca9548a::write(uint8_t byte, double) {
  channels_ = byte;
  return true;
}

void Vcnl4040::start(bool read, double) {
  index_ = read ? 2 : 0;  // a read continues a read-word after the command code: LSB next
}

bool Vcnl4040::write(uint8_t byte, double t_s) {
  if (index_ == 0) {
    cmd_ = byte;
  } else if (index_ == 1) {
    low_ = byte;
  } else if (index_ == 2) {
    const uint16_t v = static_cast<uint16_t>(low_ | (byte << 8));
    if (cmd_ == 0x03) {
      const bool was_off = shut_down();
      ps_conf_ = v;
      if (was_off && !shut_down()) next_measure_s_ = t_s + period_s();  // first measurement
    } else if (cmd_ < 16 && cmd_ != 0x08 && cmd_ != 0x0C) {
      other_[cmd_] = v;
    }
  } else {
    return false;  // a write word is three bytes
  }
  ++index_;
  return true;
}

uint16_t Vcnl4040::reg(uint8_t cmd) const {
  if (cmd == 0x03) return ps_conf_;
  if (cmd == 0x08) return ps_data_;
  if (cmd == 0x0C) return kVcnlId;
  return cmd < 16 ? other_[cmd] : 0;
}

uint8_t Vcnl4040::read(double) {
  if (index_ == 2) latched_ = reg(cmd_);  // both bytes of one measurement
  const uint8_t b = index_ == 2 ? static_cast<uint8_t>(latched_ & 0xFF)
                                : static_cast<uint8_t>(latched_ >> 8);
  ++index_;
  return b;
}

double Vcnl4040::period_s() const {
  const int duty = (ps_conf_ >> 6) & 0x3;
  const int it = (ps_conf_ >> 1) & 0x7;
  return kVcnlBasePeriodS * static_cast<double>(1 << duty) * kVcnlIntegration[it];
}

void Vcnl4040::sense(double t_s, double ps_counts) {
  if (shut_down() || t_s < next_measure_s_) return;
  const bool high_res = (ps_conf_ & 0x0800) != 0;  // PS_HD
  const double full = high_res ? 65535.0 : 4095.0;
  const double c = floor(ps_counts + 0.5);
  ps_data_ = static_cast<uint16_t>(c < 0.0 ? 0.0 : (c > full ? full : c));
  next_measure_s_ += period_s();
  if (next_measure_s_ <= t_s) next_measure_s_ = t_s + period_s();
}

void Ads1115::start(bool read, double) {
  index_ = read ? 0 : -1;  // a write starts with the pointer byte
}

bool Ads1115::write(uint8_t byte, double t_s) {
  if (index_ < 0) {
    pointer_ = byte & 0x03;
  } else if (index_ == 0) {
    first_ = byte;
  } else if (index_ == 1) {
    const uint16_t v = static_cast<uint16_t>((first_ << 8) | byte);  // MSB first
    if (pointer_ == 1) configure(v, t_s);
    if (pointer_ == 2) lo_thresh_ = v;
    if (pointer_ == 3) hi_thresh_ = v;
  } else {
    return false;
  }
  ++index_;
  return true;
}

void Ads1115::configure(uint16_t config, double t_s) {
  const bool single = (config & kAdsModeSingle) != 0;
  config_ = static_cast<uint16_t>(config & ~kAdsOs);
  if (!single || (config & kAdsOs) != 0) {  // continuous, or a single shot requested
    converting_ = true;
    next_conversion_s_ = t_s + period_s();
  }
}

uint16_t Ads1115::reg(uint8_t pointer) const {
  if (pointer == 0) return static_cast<uint16_t>(conversion_);
  if (pointer == 2) return lo_thresh_;
  if (pointer == 3) return hi_thresh_;
  return static_cast<uint16_t>(config_ | (converting_ ? 0 : kAdsOs));  // OS: 1 when idle
}

uint8_t Ads1115::read(double) {
  if (index_ == 0) latched_ = reg(pointer_);
  const uint8_t b = index_ == 0 ? static_cast<uint8_t>(latched_ >> 8)
                                : static_cast<uint8_t>(latched_ & 0xFF);
  ++index_;
  return b;
}

double Ads1115::full_scale_v() const { return kAdsFullScaleV[(config_ >> 9) & 0x7]; }
double Ads1115::period_s() const { return 1.0 / kAdsRate[(config_ >> 5) & 0x7]; }

void Ads1115::sense(double t_s, double ain01_v) {
  if (!converting_ || t_s < next_conversion_s_) return;
  // Only AIN0-AIN1 (MUX 000) is wired, to the amplifier; any other input reads 0 V.
  const double v = ((config_ >> 12) & 0x7) == 0 ? ain01_v : 0.0;
  const double code = floor(v / full_scale_v() * 32768.0 + 0.5);
  const double clamped = code > 32767.0 ? 32767.0 : (code < -32768.0 ? -32768.0 : code);
  conversion_ = static_cast<int16_t>(clamped);
  if ((config_ & kAdsModeSingle) != 0) {
    converting_ = false;  // single shot done: powered down again
    return;
  }
  next_conversion_s_ += period_s();
  if (next_conversion_s_ <= t_s) next_conversion_s_ = t_s + period_s();
}

}  // namespace hil
