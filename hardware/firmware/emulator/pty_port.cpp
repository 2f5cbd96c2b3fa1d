#include "pty_port.h"

#include <unistd.h>

namespace emu {

namespace {

// The Arduino HardwareSerial transmit buffer: a SENSORS frame that does not fit is skipped by
// the core, so at most one reading waits behind the one on the wire.
constexpr size_t kTxBufferBytes = 64;
constexpr size_t kTxHardLimit = 8192;  // beyond this even FAULT/HELLO frames are dropped
constexpr double kBurstBytes = 16.0;   // credit an idle line may save up (a FIFO's worth)

}  // namespace

PtyPort::PtyPort(const Options& opts)
    : opts_(opts), bytes_per_s_(opts.baud / 10.0), rng_(opts.seed) {}

bool PtyPort::open(std::string* slave_path, std::string* err) {
  if (!pty_.open(0, err)) return false;
  *slave_path = pty_.path();
  return true;
}

size_t PtyPort::writable() {
  return tx_.size() >= kTxBufferBytes ? 0 : kTxBufferBytes - tx_.size();
}

void PtyPort::corrupt(std::vector<uint8_t>* frame) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(rng_) < opts_.truncate_rate && frame->size() > 2) {
    std::uniform_int_distribution<size_t> cut(1, frame->size() - 2);
    frame->resize(cut(rng_));
    frame->push_back(0x00);
  }
  if (u(rng_) < opts_.bitflip_rate && frame->size() > 1) {
    std::uniform_int_distribution<size_t> pos(0, frame->size() - 2);
    std::uniform_int_distribution<int> bit(0, 7);
    (*frame)[pos(rng_)] ^= static_cast<uint8_t>(1u << bit(rng_));
  }
  if (u(rng_) < opts_.garbage_rate) {
    std::uniform_int_distribution<int> len(1, 24);
    std::uniform_int_distribution<int> byte(0, 255);
    std::vector<uint8_t> junk(static_cast<size_t>(len(rng_)));
    for (uint8_t& b : junk) b = static_cast<uint8_t>(byte(rng_));
    frame->insert(frame->begin(), junk.begin(), junk.end());
  }
}

void PtyPort::write(const uint8_t* data, size_t len) {
  std::vector<uint8_t> frame(data, data + len);
  corrupt(&frame);
  if (tx_.size() + frame.size() > kTxHardLimit) return;
  tx_.insert(tx_.end(), frame.begin(), frame.end());
}

void PtyPort::refill(double now_s) {
  if (last_s_ < 0.0) last_s_ = now_s;
  const double earned = (now_s - last_s_) * bytes_per_s_;
  last_s_ = now_s;
  if (!opts_.baud_limit) {
    tx_credit_ = rx_credit_ = 1e9;
    return;
  }
  // A busy UART clocks bytes out continuously however late we wake up to feed it, so credit
  // builds up while bytes wait; it is capped to the FIFO only when the line goes idle (below).
  const double max_backlog = 0.05 * bytes_per_s_;
  tx_credit_ = tx_credit_ + earned > max_backlog ? max_backlog : tx_credit_ + earned;
  rx_credit_ = rx_credit_ + earned > max_backlog ? max_backlog : rx_credit_ + earned;
}

void PtyPort::pump_rx(double now_s, antrum::Device* device) {
  refill(now_s);
  uint8_t buf[256];
  if (outage_) {
    while (read(pty_.master_fd(), buf, sizeof buf) > 0) {
    }  // the line is dead: what the host sends is lost
    return;
  }
  while (rx_credit_ >= 1.0) {
    size_t want = static_cast<size_t>(rx_credit_);
    if (want > sizeof buf) want = sizeof buf;
    const ssize_t got = read(pty_.master_fd(), buf, want);
    if (got > 0) {
      rx_credit_ -= static_cast<double>(got);
      device->on_bytes(buf, static_cast<size_t>(got));
    }
    if (got < static_cast<ssize_t>(want)) {  // drained: the line is idle
      if (rx_credit_ > kBurstBytes) rx_credit_ = kBurstBytes;
      break;
    }
  }
}

void PtyPort::pump_tx(double now_s) {
  refill(now_s);
  if (outage_) {
    tx_.clear();
    return;
  }
  if (!tx_.empty() && tx_credit_ >= 1.0) {
    size_t n = static_cast<size_t>(tx_credit_);
    if (n > tx_.size()) n = tx_.size();
    const ssize_t put = ::write(pty_.master_fd(), tx_.data(), n);
    if (put > 0) {  // else the pty is full (host not reading): keep the bytes for later
      tx_credit_ -= static_cast<double>(put);
      tx_.erase(tx_.begin(), tx_.begin() + put);
    }
  }
  if (tx_.empty() && tx_credit_ > kBurstBytes) tx_credit_ = kBurstBytes;
}

}  // namespace emu
