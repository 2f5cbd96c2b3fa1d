// The I2C parts board.h talks to, at the register level: what a read returns depends on what
// the firmware wrote before (configuration, pointer, channel) and on when it reads (conversion
// timing), with each part's own byte order.
//
//   TCA9548A (0x70): one control byte, bit i routes downstream channel i to the main bus.
//   VCNL4040 (0x60): 16-bit registers, command code then LSB, MSB (reads likewise). PS_DATA
//     (0x08) holds the last proximity measurement; none are taken while PS_SD (PS_CONF1 bit 0,
//     set at power-on) is 1. PS_HD (PS_CONF2 bit 3) selects 16-bit output, else 12-bit.
//   ADS1115 (0x48): pointer byte, then 16-bit registers MSB first. Conversion (0x00) holds the
//     last completed conversion; config (0x01, power-on 0x8583: single-shot, powered down)
//     sets the input, the full-scale range (PGA), continuous or single-shot, and the data rate.
#pragma once
#include <stdint.h>

namespace hil {

class I2cDevice {
 public:
  virtual ~I2cDevice() = default;
  virtual uint8_t address() const = 0;            // 7-bit
  virtual void start(bool read, double t_s) = 0;  // addressed and acknowledged
  virtual bool write(uint8_t byte, double t_s) = 0;  // false: NACK
  virtual uint8_t read(double t_s) = 0;
  virtual void stop() {}
};

class Tca9548a final : public I2cDevice {
 public:
  uint8_t address() const override { return 0x70; }
  void start(bool, double) override {}
  bool write(uint8_t byte, double) override;
  uint8_t read(double) override { return channels_; }
  uint8_t channels() const { return channels_; }

 private:
  uint8_t channels_ = 0;  // power-on: every channel off
};

// The VCNL4040's proximity channel, fed with the counts a linear sensor would give.
class Vcnl4040 final : public I2cDevice {
 public:
  uint8_t address() const override { return 0x60; }
  void start(bool read, double t_s) override;
  bool write(uint8_t byte, double t_s) override;
  uint8_t read(double t_s) override;

  // Called as simulated time passes with what the sensor sees now (PS counts, unclamped).
  void sense(double t_s, double ps_counts);
  double period_s() const;  // time between two proximity measurements

 private:
  bool shut_down() const { return (ps_conf_ & 0x0001) != 0; }
  uint16_t reg(uint8_t cmd) const;

  uint16_t ps_conf_ = 0x0001;  // PS_CONF1 (low byte) | PS_CONF2 (high byte): PS_SD = 1
  uint16_t other_[16] = {};
  uint16_t ps_data_ = 0;
  double next_measure_s_ = -1.0;
  uint8_t cmd_ = 0;
  uint8_t low_ = 0;
  int index_ = 0;
  uint16_t latched_ = 0;
};

// The ADS1115 behind the load-cell amplifier on AIN0-AIN1.
class Ads1115 final : public I2cDevice {
 public:
  uint8_t address() const override { return 0x48; }
  void start(bool read, double t_s) override;
  bool write(uint8_t byte, double t_s) override;
  uint8_t read(double t_s) override;

  // Called as simulated time passes with the differential input voltage AIN0-AIN1 now.
  void sense(double t_s, double ain01_v);
  double full_scale_v() const;
  double period_s() const;  // 1 / data rate

 private:
  void configure(uint16_t config, double t_s);
  uint16_t reg(uint8_t pointer) const;

  uint16_t config_ = 0x8583;
  uint16_t lo_thresh_ = 0x8000;
  uint16_t hi_thresh_ = 0x7FFF;
  int16_t conversion_ = 0;
  bool converting_ = false;
  double next_conversion_s_ = 0.0;
  uint8_t pointer_ = 0;
  uint8_t first_ = 0;
  int index_ = 0;
  uint16_t latched_ = 0;
};

}  // namespace hil
