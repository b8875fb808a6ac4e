// The thin hardware layer: everything the rover logic touches. The sketch implements it with the
// Arduino core (Serial, SoftwareSerial, Wire, analogRead); the host tests with fakes.
#ifndef AROA_HAL_H
#define AROA_HAL_H
#include <stdint.h>

class Hardware {
 public:
  virtual uint32_t now_ms() = 0;
  // Host link (UART0). host_read: a byte or -1. host_room: bytes writable without waiting.
  virtual int16_t host_read() = 0;
  virtual uint8_t host_room() = 0;
  virtual void host_write(const uint8_t* data, uint8_t n) = 0;
  // RoboClaw packet serial (SoftwareSerial).
  virtual void claw_write(const uint8_t* data, uint8_t n) = 0;
  virtual int16_t claw_read() = 0;
  // L3GD20: probe and configure; read the z rate in digits. false: it did not answer.
  virtual bool gyro_init() = 0;
  virtual bool gyro_read_z(int16_t& z) = 0;
  // GP2D12 on analog input i: 10-bit ADC value.
  virtual uint16_t ir_adc(uint8_t i) = 0;
};

#endif
