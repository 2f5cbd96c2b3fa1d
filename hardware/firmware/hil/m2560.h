// ATmega2560 register addresses in the data space, from avr-libc's own <avr/iom2560.h> (found
// through -idirafter /usr/lib/avr/include), so the harness and the firmware name the same
// registers. Only the *.cpp files that touch registers include this: the header defines
// hundreds of short macros (PORTA, TWCR, CS00 ...).
#pragma once

#define _AVR_IO_H_
#define _SFR_IO8(io) ((io) + 0x20)
#define _SFR_IO16(io) ((io) + 0x20)
#define _SFR_MEM8(mem) (mem)
#define _SFR_MEM16(mem) (mem)
#define _SFR_MEM32(mem) (mem)
#define _VECTOR(n) (n)
#include <avr/iom2560.h>

#ifndef _BV
#define _BV(bit) (1 << (bit))
#endif
