// The board's calibration before the board under test boots: a scratch copy of the same
// firmware is asked for its HELLO (one HELLO_REQUEST on its UART, as a host would send), so the
// sensors read right from the very first sweep, and board.h stays the only place the
// calibration is written down.
#pragma once
#include <stdint.h>

#include <string>

#include "frames.h"

namespace hil {

bool read_board_calibration(const char* elf, uint32_t f_cpu_hz, BoardCalibration* cal,
                            std::string* err);

}  // namespace hil
