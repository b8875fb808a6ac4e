#include "crc16.h"

uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc ^= (uint16_t)byte << 8;
  for (uint8_t i = 0; i < 8; i++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  return crc;
}

uint16_t crc16(const uint8_t* data, uint8_t n, uint16_t crc) {
  while (n--) crc = crc16_update(crc, *data++);
  return crc;
}
