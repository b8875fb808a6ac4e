// CRC-16/XMODEM (poly 0x1021, init 0): the RoboClaw's packet CRC (the host link uses CRC-32C).
#ifndef AROA_CRC16_H
#define AROA_CRC16_H
#include <stdint.h>

uint16_t crc16_update(uint16_t crc, uint8_t byte);
uint16_t crc16(const uint8_t* data, uint8_t n, uint16_t crc = 0);

#endif
