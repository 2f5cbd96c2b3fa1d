// The emulator's serial line: a pseudo-terminal whose bytes move no faster than a UART at the
// configured baud rate (10 bits a byte), with optional corruption and outages injected.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include <random>
#include <string>
#include <vector>

#include "device.h"
#include "hal.h"
#include "hostrun/pty.h"
#include "options.h"

namespace emu {

class PtyPort final : public antrum::SerialPort {
 public:
  explicit PtyPort(const Options& opts);

  // Creates the pty (hostrun::Pty); returns false with a message in *err.
  bool open(std::string* slave_path, std::string* err);
  int master_fd() const { return pty_.master_fd(); }

  size_t writable() override;
  void write(const uint8_t* data, size_t len) override;

  bool wants_read() const { return rx_credit_ >= 1.0 || outage_; }
  void set_outage(bool on) { outage_ = on; }
  // Moves received bytes (within the byte budget) into the device.
  void pump_rx(double now_s, antrum::Device* device);
  // Moves queued bytes (within the byte budget) into the pty.
  void pump_tx(double now_s);

 private:
  void refill(double now_s);
  void corrupt(std::vector<uint8_t>* frame);

  const Options& opts_;
  hostrun::Pty pty_;
  std::vector<uint8_t> tx_;
  double bytes_per_s_;
  double tx_credit_ = 0.0;
  double rx_credit_ = 0.0;
  double last_s_ = -1.0;
  bool outage_ = false;
  std::mt19937 rng_;
};

}  // namespace emu
