#include "i2c_bus.h"

#include <avr_twi.h>
#include <sim_avr.h>
#include <sim_io.h>

namespace hil {

const char* part_name(Part p) {
  switch (p) {
    case Part::kMux:
      return "mux";
    case Part::kProx:
      return "prox";
    case Part::kForce:
      return "force";
  }
  return "?";
}

I2cBus::I2cBus(avr_t* avr, const Events& events, const double* first_hello_s)
    : events_(events), first_hello_s_(first_hello_s) {
  to_master_ = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
  avr_irq_t* from_master = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT);
  avr_irq_register_notify(from_master, on_master, this);
}

bool I2cBus::add_fault(const SensorFault& f) {
  if (n_faults_ >= kMaxFaults || f.channel < 0 || f.channel >= kChannels) return false;
  faults_[n_faults_++] = f;
  return true;
}

bool I2cBus::active(const SensorFault& f, double t_s) const {
  if (*first_hello_s_ < 0.0) return false;
  const double begin = *first_hello_s_ + f.after_s;
  return t_s >= begin && (f.for_s < 0.0 || t_s < begin + f.for_s);
}

bool I2cBus::answers(Part p, int ch, double t_s) const {
  for (int i = 0; i < n_faults_; ++i) {
    const SensorFault& f = faults_[i];
    if (f.kind == FaultKind::kNack && f.part == p && (p == Part::kMux || f.channel == ch) &&
        active(f, t_s)) {
      return false;
    }
  }
  return true;
}

bool I2cBus::routed(const SensorFault& f) const {
  return f.part == Part::kMux || (mux_.channels() & (1u << f.channel)) != 0;
}

bool I2cBus::sda_held_low() const {
  const double t_s = events_.clock().t_s();
  for (int i = 0; i < n_faults_; ++i) {
    const SensorFault& f = faults_[i];
    if (f.kind == FaultKind::kSdaLow && active(f, t_s) && routed(f)) return true;
  }
  return false;
}

void I2cBus::update(double t_s) {
  for (int i = 0; i < n_faults_; ++i) {
    const bool now = active(faults_[i], t_s);
    if (now == was_active_[i]) continue;
    was_active_[i] = now;
    const SensorFault& f = faults_[i];
    events_.emitf(now ? "sensor_fault_begin" : "sensor_fault_end", f.channel, i, "part=%s kind=%s",
                  part_name(f.part), f.kind == FaultKind::kNack ? "nack" : "sda-low");
  }
}

void I2cBus::on_start(uint8_t addr8, double t_s) {
  const uint8_t addr7 = addr8 >> 1;
  const bool read = (addr8 & 1) != 0;
  n_selected_ = 0;
  addr8_ = addr8;
  if (addr7 == mux_.address() && answers(Part::kMux, 0, t_s)) selected_[n_selected_++] = &mux_;
  for (int ch = 0; ch < kChannels; ++ch) {
    if ((mux_.channels() & (1u << ch)) == 0) continue;
    if (addr7 == prox_[ch].address() && answers(Part::kProx, ch, t_s)) {
      selected_[n_selected_++] = &prox_[ch];
    }
    if (addr7 == force_[ch].address() && answers(Part::kForce, ch, t_s)) {
      selected_[n_selected_++] = &force_[ch];
    }
  }
  for (int i = 0; i < n_selected_; ++i) selected_[i]->start(read, t_s);
  // No reply is a NACK: simavr's master sees no ACK bit.
  if (n_selected_ > 0) avr_raise_irq(to_master_, avr_twi_irq_msg(TWI_COND_ACK, addr8, 1));
}

// One message of simavr's TWI master. Several parts answering at once (two channels enabled)
// share the open-drain bus: a read returns the AND of their bytes.
void I2cBus::on_master(avr_irq_t*, uint32_t value, void* param) {
  auto* self = static_cast<I2cBus*>(param);
  avr_twi_msg_irq_t msg;
  msg.u.v = value;
  const double t_s = self->events_.clock().t_s();
  if (msg.u.twi.msg & TWI_COND_STOP) {
    for (int i = 0; i < self->n_selected_; ++i) self->selected_[i]->stop();
    self->n_selected_ = 0;
  }
  if (msg.u.twi.msg & TWI_COND_START) self->on_start(msg.u.twi.addr, t_s);
  if (self->n_selected_ == 0) return;
  if (msg.u.twi.msg & TWI_COND_WRITE) {
    bool ack = false;
    for (int i = 0; i < self->n_selected_; ++i) {
      ack |= self->selected_[i]->write(msg.u.twi.data, t_s);
    }
    if (ack) avr_raise_irq(self->to_master_, avr_twi_irq_msg(TWI_COND_ACK, self->addr8_, 1));
  }
  if (msg.u.twi.msg & TWI_COND_READ) {
    uint8_t byte = 0xFF;
    for (int i = 0; i < self->n_selected_; ++i) byte &= self->selected_[i]->read(t_s);
    avr_raise_irq(self->to_master_, avr_twi_irq_msg(TWI_COND_READ, self->addr8_, byte));
  }
}

}  // namespace hil
