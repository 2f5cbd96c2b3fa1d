"""The real rig over a serial line: pure codec (`codec`, `cobs`, `crc`, `calibration`), the
transport and link layers and `SerialRig` (`rig`). The wire protocol is hardware/PROTOCOL.md;
the host-built firmware it talks to in the tests is hardware/firmware/host."""
