#include "uart_bridge.h"

#include <math.h>
#include <termios.h>
#include <unistd.h>

#include <avr_uart.h>
#include <sim_io.h>

#include "m2560.h"

namespace hil {

namespace {

constexpr size_t kMaxHostBacklog = 65536;  // bytes the host has not read: then they are lost
constexpr double kBaudCheckS = 0.1;

const double kStandardBauds[] = {300,    600,    1200,   2400,   4800,   9600,    14400,
                                 19200,  28800,  38400,  57600,  76800,  115200,  230400,
                                 250000, 460800, 500000, 921600, 1000000, 2000000};

double nearest_standard(double baud) {
  double best = kStandardBauds[0];
  for (double b : kStandardBauds) {
    if (fabs(log(baud / b)) < fabs(log(baud / best))) best = b;
  }
  return best;
}

double termios_baud(speed_t s) {
  static const struct {
    speed_t code;
    double baud;
  } kCodes[] = {{B300, 300},       {B600, 600},       {B1200, 1200},     {B2400, 2400},
                {B4800, 4800},     {B9600, 9600},     {B19200, 19200},   {B38400, 38400},
                {B57600, 57600},   {B115200, 115200}, {B230400, 230400}, {B460800, 460800},
                {B500000, 500000}, {B921600, 921600}, {B1000000, 1000000}};
  for (const auto& c : kCodes) {
    if (c.code == s) return c.baud;
  }
  return 0.0;
}

const char* parity_letter(int parity) { return parity == 0 ? "N" : (parity == 1 ? "E" : "O"); }

// tolerance() takes tens of milliseconds: remembered per frame format and sampling.
void receiver_window(const UartFormat& f, int samples, double* lo, double* hi) {
  struct Entry {
    int data_bits, parity, stop_bits, samples;
    double lo, hi;
  };
  static Entry cache[8];
  static int n = 0;
  for (int i = 0; i < n; ++i) {
    const Entry& e = cache[i];
    if (e.data_bits == f.data_bits && e.parity == f.parity && e.stop_bits == f.stop_bits &&
        e.samples == samples) {
      *lo = e.lo, *hi = e.hi;
      return;
    }
  }
  tolerance(f, samples, lo, hi);
  if (n < 8) cache[n++] = {f.data_bits, f.parity, f.stop_bits, samples, *lo, *hi};
}

}  // namespace

UartBridge::UartBridge(avr_t* avr, avr_uart_t* uart0, const Events& events,
                       FrameSnooper* from_device, FrameSnooper* from_host, double host_baud,
                       uint32_t seed)
    : avr_(avr),
      uart_(uart0),
      events_(events),
      from_device_(from_device),
      from_host_(from_host),
      host_baud_override_(host_baud),
      rng_(seed) {
  to_avr_ = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          on_output, this);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                          on_xoff, this);
  // After simavr's own handlers (UBRR0L, UCSR0B); UCSR0C has none, so ours stores it.
  avr_register_io_write(avr, UBRR0L, on_config, this);
  avr_register_io_write(avr, UCSR0C, on_config, this);
  avr_register_io_write(avr, UCSR0B, on_enable, this);
  // The sketch's 8N1, at both samplings, before simulated time starts to run.
  double lo, hi;
  receiver_window(UartFormat{}, 8, &lo, &hi);
  receiver_window(UartFormat{}, 16, &lo, &hi);
}

bool UartBridge::open(std::string* slave_path, std::string* err) {
  // Not the lowest free pty number but the fourth (hostrun::Pty): a pty another process has
  // just closed would come back at once, with a host perhaps still reconnecting to it.
  if (!pty_.open(3, err)) return false;
  *slave_path = pty_.path();
  termios tio;
  if (tcgetattr(pty_.slave_fd(), &tio) != 0) {
    *err = "tcgetattr failed";
    return false;
  }
  pty_default_baud_ = termios_baud(cfgetospeed(&tio));
  host_present_ = host_baud_override_ > 0.0;
  read_host_baud();
  return true;
}

void UartBridge::on_config(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param) {
  if (addr == UCSR0C) avr_core_watch_write(avr, addr, v);
  static_cast<UartBridge*>(param)->reconfigure();
}

void UartBridge::reconfigure() {
  const uint8_t* d = avr_->data;
  UartLine l;
  l.ubrr = ((d[UBRR0H] & 0x0F) << 8) | d[UBRR0L];
  l.u2x = (d[UCSR0A] & _BV(U2X0)) != 0;
  const int ucsz = ((d[UCSR0C] >> UCSZ00) & 0x03) | ((d[UCSR0B] & _BV(UCSZ02)) ? 4 : 0);
  l.format.data_bits = ucsz == 7 ? 9 : 5 + (ucsz & 0x03);
  const int upm = (d[UCSR0C] >> UPM00) & 0x03;
  l.format.parity = upm == 2 ? 1 : (upm == 3 ? 2 : 0);
  l.format.stop_bits = (d[UCSR0C] & _BV(USBS0)) ? 2 : 1;
  const int cycles_per_bit = (l.ubrr + 1) * (l.u2x ? 8 : 16);
  l.avr_baud = static_cast<double>(avr_->frequency) / cycles_per_bit;
  l.nominal_baud = nearest_standard(l.avr_baud);
  l.error_pct = 100.0 * (l.avr_baud / l.nominal_baud - 1.0);
  uart_->cycles_per_byte = static_cast<avr_cycle_count_t>(cycles_per_bit) * l.format.frame_bits();
  receiver_window(l.format, l.u2x ? 8 : 16, &l.avr_rx_lo, &l.avr_rx_hi);
  receiver_window(l.format, 16, &l.host_rx_lo, &l.host_rx_hi);
  const bool same_format = l.format.frame_bits() == line_.format.frame_bits() &&
                           l.format.parity == line_.format.parity && l.u2x == line_.u2x;
  if (l.ubrr != line_.ubrr || !same_format) logged_ = false;
  line_ = l;
}

// Serial.begin() ends by enabling the receiver and transmitter (UCSR0B): log the line then.
void UartBridge::on_enable(avr_t* avr, avr_io_addr_t, uint8_t, void* param) {
  auto* self = static_cast<UartBridge*>(param);
  if (self->logged_ || (avr->data[UCSR0B] & (_BV(RXEN0) | _BV(TXEN0))) == 0) return;
  self->logged_ = true;
  const UartLine& l = self->line_;
  self->events_.emitf("uart0", kNoBellow, lround(l.avr_baud),
                      "ubrr=%d u2x=%d frame=%d%s%d baud=%.2f nominal=%.0f error_pct=%.3f "
                      "avr_rx_window=%.4f..%.4f host_rx_window=%.4f..%.4f",
                      l.ubrr, l.u2x ? 1 : 0, l.format.data_bits, parity_letter(l.format.parity),
                      l.format.stop_bits, l.avr_baud, l.nominal_baud, l.error_pct, l.avr_rx_lo,
                      l.avr_rx_hi, l.host_rx_lo, l.host_rx_hi);
  self->host_baud_ = 0.0;  // log the host's side against this line too
  self->read_host_baud();
}

void UartBridge::read_host_baud() {
  double baud = host_baud_override_;
  termios tio;
  if (baud <= 0.0 && tcgetattr(pty_.slave_fd(), &tio) == 0) {
    baud = termios_baud(cfgetospeed(&tio));
  }
  if (baud <= 0.0 || baud == host_baud_) return;
  host_baud_ = baud;
  if (baud != pty_default_baud_) host_present_ = true;
  const UartLine& l = line_;
  if (l.avr_baud <= 0.0) return;  // Serial.begin() has not run yet: logged once it has
  const bool up_ok = l.avr_baud / baud >= l.host_rx_lo && l.avr_baud / baud <= l.host_rx_hi;
  const bool down_ok = baud / l.avr_baud >= l.avr_rx_lo && baud / l.avr_baud <= l.avr_rx_hi;
  events_.emitf("host_baud", kNoBellow, lround(baud), "avr_over_host=%.5f within_windows=%d",
                l.avr_baud / baud, up_ok && down_ok ? 1 : 0);
}

uint64_t UartBridge::host_char_cycles() const {
  const double baud = host_baud_ > 0.0 ? host_baud_ : 115200.0;
  return static_cast<uint64_t>(line_.format.frame_bits() * avr_->frequency / baud + 0.5);
}

void UartBridge::on_xoff(avr_irq_t*, uint32_t value, void* param) {
  static_cast<UartBridge*>(param)->xoff_ = value != 0;
}

avr_cycle_count_t UartBridge::deliver(avr_t* avr, avr_cycle_count_t when, void* param) {
  auto* self = static_cast<UartBridge*>(param);
  if (self->to_avr_queue_.empty()) return 0;
  const uint64_t step = self->host_char_cycles();
  if (self->xoff_ || (avr->data[UCSR0B] & _BV(RXEN0)) == 0) return when + step;  // not now
  const uint8_t sent = self->to_avr_queue_.front();
  self->to_avr_queue_.pop_front();
  std::uniform_real_distribution<double> phase(0.0, 1.0);
  const Received r = receive(sent, self->line_.format, self->host_baud_, self->line_.avr_baud,
                             self->line_.u2x ? 8 : 16, phase(self->rng_));
  ++self->bytes_to_avr_;
  if (!r.intact(sent)) ++self->garbled_to_avr_;
  self->from_host_->feed(static_cast<uint8_t>(r.value));
  avr_raise_irq(self->to_avr_, r.value | (r.framing_error ? UART_INPUT_FE : 0));
  self->line_free_cycle_ = when + step;
  return self->to_avr_queue_.empty() ? 0 : when + step;
}

void UartBridge::on_output(avr_irq_t*, uint32_t value, void* param) {
  auto* self = static_cast<UartBridge*>(param);
  const uint8_t sent = static_cast<uint8_t>(value);
  self->from_device_->feed(sent);
  const uint64_t due = self->avr_->cycle + self->uart_->cycles_per_byte;
  if (!self->host_present_) {
    ++self->bytes_before_host_;
    self->to_host_queue_.emplace_back(due, sent);
    return;
  }
  std::uniform_real_distribution<double> phase(0.0, 1.0);
  const Received r = receive(sent, self->line_.format, self->line_.avr_baud, self->host_baud_, 16,
                             phase(self->rng_));
  ++self->bytes_to_host_;
  if (!r.intact(sent)) ++self->garbled_to_host_;
  // A Linux tty hands over a character with a framing error as 0x00.
  const uint8_t got = r.framing_error ? 0x00 : static_cast<uint8_t>(r.value);
  self->to_host_queue_.emplace_back(due, got);
}

void UartBridge::read_host() {
  uint8_t buf[512];
  ssize_t got = 0;
  bool any = false;
  while ((got = ::read(pty_.master_fd(), buf, sizeof buf)) > 0) {
    to_avr_queue_.insert(to_avr_queue_.end(), buf, buf + got);
    any = true;
  }
  if (!any) return;
  host_present_ = true;
  read_host_baud();  // the host configured the port before writing to it
  if (avr_cycle_timer_status(avr_, deliver, this) == 0) {
    const uint64_t now = avr_->cycle;
    avr_cycle_timer_register(avr_, line_free_cycle_ > now ? line_free_cycle_ - now : 0, deliver,
                             this);
  }
}

void UartBridge::write_host() {
  uint8_t buf[1024];
  size_t n = 0;
  const uint64_t now = avr_->cycle;
  for (const auto& [due, byte] : to_host_queue_) {
    if (due > now || n == sizeof buf) break;
    buf[n++] = byte;
  }
  if (n == 0) return;
  const ssize_t put = ::write(pty_.master_fd(), buf, n);
  const size_t done = put > 0 ? static_cast<size_t>(put) : 0;
  to_host_queue_.erase(to_host_queue_.begin(), to_host_queue_.begin() + done);
  while (to_host_queue_.size() > kMaxHostBacklog) {  // the host stopped reading: a UART drops
    to_host_queue_.pop_front();
    ++lost_to_host_;
  }
}

void UartBridge::service() {
  if (avr_->cycle >= next_baud_check_) {
    read_host_baud();
    next_baud_check_ = avr_->cycle + static_cast<uint64_t>(kBaudCheckS * avr_->frequency);
  }
  read_host();
  write_host();
}

}  // namespace hil
