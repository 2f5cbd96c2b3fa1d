// Bus timing for simavr's TWI master. simavr 1.6 completes a START at once and every byte in
// 9 us whatever the bit rate, and a STOP at once; the AVR does them at the SCL clock set by
// TWBR and the TWSR prescaler, SCL = F_CPU / (16 + 2 TWBR 4^TWPS) (400 kHz for Wire.setClock
// (400000): TWBR 12). This wraps the TWCR write handler: after simavr arms its status timer,
// it is re-armed to one SCL period for a (repeated) START and nine for a byte with its ACK,
// and TWSTO stays set for one SCL period. While a part holds SDA low (I2cBus) a START or a
// STOP never completes, as on the real bus; Wire's timeout then resets the TWI.
#pragma once
#include <stdint.h>

#include <sim_avr.h>
#include <sim_cycle_timers.h>

#include "events.h"
#include "i2c_bus.h"

struct avr_twi_t;

namespace hil {

class TwiTiming {
 public:
  TwiTiming(avr_t* avr, avr_twi_t* twi, const Events& events, const I2cBus& bus);

  double scl_hz() const;
  uint64_t stalled_starts() const { return stalled_starts_; }

 private:
  static void on_twcr(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param);
  static void on_twbr(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param);
  static avr_cycle_count_t stop_done(avr_t* avr, avr_cycle_count_t when, void* param);
  void retime_status();
  uint64_t scl_cycles(int periods) const;

  avr_t* avr_;
  avr_twi_t* twi_;
  const Events& events_;
  const I2cBus& bus_;
  avr_io_write_t simavr_write_ = nullptr;
  void* simavr_param_ = nullptr;
  avr_cycle_timer_t armed_timer_ = nullptr;
  avr_cycle_count_t armed_when_ = 0;
  uint64_t stalled_starts_ = 0;
  bool stalled_ = false;
};

}  // namespace hil
