// The board's I2C bus behind the AVR's TWI: the TCA9548A on the main bus and, behind each of its
// five channels, a VCNL4040 and an ADS1115 (board.h's addresses). simavr's TWI master sends us
// START (with the address byte), WRITE, READ and STOP; a part that is addressed answers ACK and
// data. Faults a sensor can have on a rig, injected at a time counted from the first HELLO:
//   nack    the part stops answering (unpowered, broken wire): its address is not acknowledged;
//   sda-low the part holds SDA low (a slave stuck mid-byte): while it is routed to the main bus
//           (the mux itself, or a part behind an enabled channel) no START or STOP can complete.
#pragma once
#include <stdint.h>

#include "events.h"
#include "i2c_devices.h"

struct avr_t;
struct avr_irq_t;

namespace hil {

constexpr int kChannels = 5;

enum class Part { kMux, kProx, kForce };
enum class FaultKind { kNack, kSdaLow };

struct SensorFault {
  Part part = Part::kProx;
  int channel = 0;
  FaultKind kind = FaultKind::kNack;
  double after_s = 0.0;  // from the first HELLO
  double for_s = -1.0;   // < 0: until the end
};

class I2cBus {
 public:
  static constexpr int kMaxFaults = 8;

  I2cBus(avr_t* avr, const Events& events, const double* first_hello_s);

  bool add_fault(const SensorFault& f);
  void update(double t_s);  // logs faults beginning and ending
  bool sda_held_low() const;

  Vcnl4040& prox(int ch) { return prox_[ch]; }
  Ads1115& force(int ch) { return force_[ch]; }
  const Tca9548a& mux() const { return mux_; }

 private:
  static void on_master(avr_irq_t* irq, uint32_t value, void* param);
  void on_start(uint8_t addr8, double t_s);
  bool active(const SensorFault& f, double t_s) const;
  bool answers(Part p, int ch, double t_s) const;
  bool routed(const SensorFault& f) const;

  const Events& events_;
  const double* first_hello_s_;
  avr_irq_t* to_master_ = nullptr;
  Tca9548a mux_;
  Vcnl4040 prox_[kChannels];
  Ads1115 force_[kChannels];
  I2cDevice* selected_[1 + 2 * kChannels] = {};
  int n_selected_ = 0;
  uint8_t addr8_ = 0;
  SensorFault faults_[kMaxFaults];
  bool was_active_[kMaxFaults] = {};
  int n_faults_ = 0;
};

const char* part_name(Part p);

}  // namespace hil
