// The test bench around the board: the bellow plant of the emulator (emulator/plant.cpp, the
// same code), driven through the valve pins and seen through the I2C sensors, with the board's
// calibration (from its HELLO) as the sensors' and the valves' transfer function:
//   VCNL4040 PS counts = disp_m / disp_m_per_count + disp_offset   (linear: see README)
//   amplifier volts    = (force_n / force_n_per_count + force_offset) x 125 uV, the ADS1115's
//                        LSB at the +-4.096 V range the calibration was taken with (board.h)
//   chamber set-point  = ValvePins::command_pa (the inverse of PwmValves' duty map)
#pragma once

#include "frames.h"
#include "i2c_bus.h"
#include "options.h"
#include "plant.h"
#include "valves.h"

namespace hil {

class Bench {
 public:
  Bench(const Options& opts, const BoardCalibration& cal, ValvePins* valves, I2cBus* bus);

  void step(double t_s, double dt_s);  // valves -> plant -> sensors, one plant step
  // The plant alone through wall time the AVR did not see (the pacer dropped it), in steps of
  // h_s on the valves' outputs as they are: a bellow does not stop when the harness does.
  void coast(double dropped_s, double h_s);
  const emu::Plant& plant() const { return plant_; }

 private:
  const BoardCalibration& cal_;
  ValvePins* valves_;
  I2cBus* bus_;
  emu::Plant plant_;
};

emu::PlantParams plant_params(const Options& opts);

}  // namespace hil
