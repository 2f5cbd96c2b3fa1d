// Host-side checks of the firmware core (CRC, COBS, framing, device state machine) on a fake
// clock: `antrum-emulator --self-test` exits 0 when all pass.
#pragma once

namespace emu {

int run_self_test();

}  // namespace emu
