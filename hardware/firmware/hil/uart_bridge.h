// UART0 (the Mega's USB-serial line) bridged to a pseudo-terminal with the line's timing:
//   - the AVR's baud rate from the registers the firmware set (UBRR0, U2X0, frame format in
//     UCSR0C), and simavr's byte time corrected to it (simavr 1.6 always counts a parity bit);
//   - the host's baud rate from the pty's termios (what pyserial asked for), or --host-baud;
//   - host bytes enter the AVR one per host character time; AVR bytes reach the host one
//     character time after the firmware writes UDR0;
//   - every character in either direction goes through the bit-level receiver model
//     (uart_bits.h) at the two ends' baud rates, so a mismatch beyond tolerance garbles it;
//     until a host is there (it has written, or set the pty's speed) the AVR's characters
//     have no receiver to be garbled by: they wait in the pty as sent, counted apart.
#pragma once
#include <stdint.h>

#include <deque>
#include <random>
#include <string>
#include <utility>

#include <sim_avr.h>

#include "events.h"
#include "frames.h"
#include "hostrun/pty.h"
#include "uart_bits.h"

struct avr_uart_t;
struct avr_irq_t;

namespace hil {

struct UartLine {
  int ubrr = 0;
  bool u2x = false;
  UartFormat format;
  double avr_baud = 0.0;
  double nominal_baud = 0.0;  // the standard rate nearest to avr_baud
  double error_pct = 0.0;     // avr_baud against nominal_baud
  double avr_rx_lo = 1.0, avr_rx_hi = 1.0;    // tx/rx ratios the AVR's receiver accepts
  double host_rx_lo = 1.0, host_rx_hi = 1.0;  // and a 16x-oversampling host receiver
};

class UartBridge {
 public:
  UartBridge(avr_t* avr, avr_uart_t* uart0, const Events& events, FrameSnooper* from_device,
             FrameSnooper* from_host, double host_baud, uint32_t seed);

  bool open(std::string* slave_path, std::string* err);
  void service();  // host bytes in, due AVR bytes out; call often (every plant step)

  const UartLine& line() const { return line_; }
  double host_baud() const { return host_baud_; }
  long garbled_to_avr() const { return garbled_to_avr_; }
  long garbled_to_host() const { return garbled_to_host_; }
  long bytes_to_avr() const { return bytes_to_avr_; }
  long bytes_to_host() const { return bytes_to_host_; }
  long bytes_before_host() const { return bytes_before_host_; }

 private:
  static void on_output(avr_irq_t* irq, uint32_t value, void* param);
  static void on_xoff(avr_irq_t* irq, uint32_t value, void* param);
  static void on_config(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param);
  static void on_enable(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param);
  static avr_cycle_count_t deliver(avr_t* avr, avr_cycle_count_t when, void* param);
  void reconfigure();
  void read_host_baud();
  void read_host();
  void write_host();
  uint64_t host_char_cycles() const;

  avr_t* avr_;
  avr_uart_t* uart_;
  const Events& events_;
  FrameSnooper* from_device_;
  FrameSnooper* from_host_;
  avr_irq_t* to_avr_ = nullptr;
  double host_baud_override_;
  double host_baud_ = 0.0;
  UartLine line_;
  bool logged_ = false;
  bool xoff_ = false;
  hostrun::Pty pty_;
  std::deque<uint8_t> to_avr_queue_;
  std::deque<std::pair<uint64_t, uint8_t>> to_host_queue_;  // (cycle due at the host, byte)
  uint64_t line_free_cycle_ = 0;  // host -> AVR: when the next character may start
  uint64_t next_baud_check_ = 0;
  std::mt19937 rng_;
  long garbled_to_avr_ = 0, garbled_to_host_ = 0, bytes_to_avr_ = 0, bytes_to_host_ = 0;
  long lost_to_host_ = 0;
  long bytes_before_host_ = 0;
  bool host_present_ = false;
  double pty_default_baud_ = 0.0;  // the speed a new pty has: no host has configured it yet
};

}  // namespace hil
