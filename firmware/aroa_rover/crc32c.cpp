#include "crc32c.h"

uint32_t crc32c_update(uint32_t reg, const uint8_t* data, uint8_t n) {
  while (n--) {
    reg ^= *data++;
    for (uint8_t i = 0; i < 8; i++) reg = (reg & 1) ? (reg >> 1) ^ 0x82F63B78UL : reg >> 1;
  }
  return reg;
}
