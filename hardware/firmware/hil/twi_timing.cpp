#include "twi_timing.h"

#include <avr_twi.h>
#include <sim_io.h>

#include "m2560.h"

namespace hil {

namespace {

constexpr uint8_t kStatusStart = 0x08;
constexpr uint8_t kStatusRepeatedStart = 0x10;
constexpr int kByteScl = 9;  // eight data bits and the ACK bit

}  // namespace

TwiTiming::TwiTiming(avr_t* avr, avr_twi_t* twi, const Events& events, const I2cBus& bus)
    : avr_(avr), twi_(twi), events_(events), bus_(bus) {
  const avr_io_addr_t a = AVR_DATA_TO_IO(TWCR);
  simavr_write_ = avr->io[a].w.c;
  simavr_param_ = avr->io[a].w.param;
  avr->io[a].w.c = on_twcr;
  avr->io[a].w.param = this;
  avr_register_io_write(avr, TWBR, on_twbr, this);
}

double TwiTiming::scl_hz() const {
  const int prescale = 1 << (2 * (avr_->data[TWSR] & 0x03));
  return static_cast<double>(avr_->frequency) / (16.0 + 2.0 * avr_->data[TWBR] * prescale);
}

uint64_t TwiTiming::scl_cycles(int periods) const {
  return static_cast<uint64_t>(periods * static_cast<double>(avr_->frequency) / scl_hz() + 0.5);
}

void TwiTiming::on_twbr(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param) {
  auto* self = static_cast<TwiTiming*>(param);
  avr_core_watch_write(avr, addr, v);
  self->events_.emitf("twi_clock", kNoBellow, static_cast<long>(self->scl_hz() + 0.5),
                      "twbr=%u twps=%u", v, avr->data[TWSR] & 0x03);
}

void TwiTiming::on_twcr(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param) {
  auto* self = static_cast<TwiTiming*>(param);
  const bool stop_before = (avr->data[TWCR] & _BV(TWSTO)) != 0;
  self->simavr_write_(avr, addr, v, self->simavr_param_);
  self->retime_status();
  const bool enabled = (avr->data[TWCR] & _BV(TWEN)) != 0;
  if (!enabled) {
    avr_cycle_timer_cancel(avr, stop_done, self);
    return;
  }
  if (!stop_before && (v & _BV(TWSTO)) != 0) {
    // simavr has sent the STOP and cleared TWSTO; the bus needs an SCL period for it.
    avr->data[TWCR] |= _BV(TWSTO);
    if (!self->bus_.sda_held_low()) {
      avr_cycle_timer_register(avr, self->scl_cycles(1), stop_done, self);
    }
  }
}

avr_cycle_count_t TwiTiming::stop_done(avr_t* avr, avr_cycle_count_t, void*) {
  avr->data[TWCR] &= static_cast<uint8_t>(~_BV(TWSTO));
  return 0;
}

// simavr's status timer is the one cycle timer whose parameter is the TWI module. A timer we
// re-armed ourselves is recognised by its time and left alone.
void TwiTiming::retime_status() {
  avr_cycle_timer_slot_p slot = avr_->cycle_timers.timer;
  while (slot != nullptr && slot->param != twi_) slot = slot->next;
  if (slot == nullptr || (slot->timer == armed_timer_ && slot->when == armed_when_)) return;
  const avr_cycle_timer_t timer = slot->timer;
  const uint8_t next = twi_->next_twstate;
  const bool start = next == kStatusStart || next == kStatusRepeatedStart;
  if (start && bus_.sda_held_low()) {
    avr_cycle_timer_cancel(avr_, timer, twi_);  // SDA low: the START never happens
    ++stalled_starts_;
    if (!stalled_) events_.emit("twi_start_stalled", kNoBellow, static_cast<long>(stalled_starts_));
    stalled_ = true;
    return;
  }
  if (start) stalled_ = false;
  const uint64_t delay = scl_cycles(start ? 1 : kByteScl);
  avr_cycle_timer_register(avr_, delay, timer, twi_);
  armed_timer_ = timer;
  armed_when_ = avr_->cycle + delay;
}

}  // namespace hil
