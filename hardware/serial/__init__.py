"""The real rig over a serial line: pure codec (`codec`, `cobs`, `crc`, `calibration`), the
transport and link layers, `SerialRig` (`rig`), and the host-built firmware emulator
(`emulator`). The wire protocol is hardware/PROTOCOL.md."""
