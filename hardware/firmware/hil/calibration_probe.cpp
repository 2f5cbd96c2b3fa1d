#include "calibration_probe.h"

#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_io.h>

#include "events.h"
#include "m2560.h"
#include "mcu.h"

namespace hil {

namespace {

void to_snooper(avr_irq_t*, uint32_t value, void* param) {
  static_cast<FrameSnooper*>(param)->feed(static_cast<uint8_t>(value));
}

}  // namespace

bool read_board_calibration(const char* elf, uint32_t f_cpu_hz, BoardCalibration* cal,
                            std::string* err) {
  Mcu scratch;
  if (!scratch.load(elf, f_cpu_hz, err)) return false;
  avr_t* avr = scratch.avr();
  const SimClock clock = scratch.clock();
  const Events quiet(clock, true);
  double first_hello_s = -1.0;
  FrameSnooper snooper(FrameSnooper::Side::kFromDevice, quiet, cal, &first_hello_s);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          to_snooper, &snooper);
  avr_irq_t* input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  const uint64_t give_up = clock.cycles(0.5);
  // Until setup() has enabled the receiver (Serial.begin).
  while ((avr->data[UCSR0B] & _BV(RXEN0)) == 0 && clock.now() < give_up) {
    if (!scratch.run_to(clock.now() + clock.cycles(1e-4))) break;
  }
  uint8_t frame[antrum::kMaxWireFrame + 1] = {0x00};  // a leading delimiter, as SerialRig sends
  const size_t n = 1 + antrum::encode_frame(antrum::kProtocolVersion, antrum::kHelloRequest, 0,
                                            nullptr, 0, frame + 1, sizeof frame - 1);
  for (size_t i = 0; i < n; ++i) {
    avr_raise_irq(input, frame[i]);
    scratch.run_to(clock.now() + clock.cycles(100e-6));  // about one character at 115200 Bd
  }
  while (!cal->known && clock.now() < give_up) {
    if (!scratch.run_to(clock.now() + clock.cycles(1e-3))) break;
  }
  if (!cal->known) *err = "the firmware sent no HELLO within 0.5 s of simulated time";
  return cal->known;
}

}  // namespace hil
