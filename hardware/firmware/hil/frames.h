// Reads the protocol frames going past on the serial line (hardware/PROTOCOL.md), with the
// firmware core's own parser: the firmware's HELLO gives the board's calibration (board.h,
// compiled into the binary) that the sensor and valve models use; every host frame the AVR
// receives and every FAULT it sends is logged; the rest is counted.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "events.h"
#include "protocol.h"

namespace hil {

// What the firmware announced in its HELLO: counts -> SI as (counts - offset) x per_count.
struct BoardCalibration {
  bool known = false;
  int n_bellows = 0;
  int stream_hz = 0;
  double pressure_min_pa = 0.0;
  double pressure_max_pa = 0.0;
  double disp_m_per_count[antrum::kMaxBellows] = {};
  double disp_offset[antrum::kMaxBellows] = {};
  double force_n_per_count[antrum::kMaxBellows] = {};
  double force_offset[antrum::kMaxBellows] = {};
};

struct FrameCounts {
  long ok = 0;
  long bad = 0;
  long sensors = 0;
  long faults = 0;
  long hellos = 0;
};

class FrameSnooper {
 public:
  enum class Side { kFromDevice, kFromHost };

  FrameSnooper(Side side, const Events& events, BoardCalibration* cal, double* first_hello_s);
  void feed(uint8_t byte);
  const FrameCounts& counts() const { return counts_; }

 private:
  void on_frame();
  void on_device_frame(const antrum::FrameView& f);
  void on_host_frame(const antrum::FrameView& f);

  Side side_;
  const Events& events_;
  BoardCalibration* cal_;
  double* first_hello_s_;
  uint8_t buf_[antrum::kMaxWireFrame];
  size_t len_ = 0;
  bool overflow_ = false;
  FrameCounts counts_;
};

}  // namespace hil
