// CRC-32C (Castagnoli): reflected poly 0x82F63B78, init and final xor 0xFFFFFFFF. The host link's
// check (PROTOCOL.md); bitwise, as a 48-byte frame costs about 0.5 ms at 16 MHz and no table.
#ifndef AROA_CRC32C_H
#define AROA_CRC32C_H
#include <stdint.h>

// The CRC register before the final xor: start with 0xFFFFFFFF, feed, then xor with 0xFFFFFFFF.
uint32_t crc32c_update(uint32_t reg, const uint8_t* data, uint8_t n);
static inline uint32_t crc32c(const uint8_t* data, uint8_t n) { return crc32c_update(0xFFFFFFFFUL, data, n) ^ 0xFFFFFFFFUL; }

#endif
