// RoboClaw packet serial (SOURCES.md): packet builders, reply checks, and one transaction at a
// time polled from the main loop, so a missing controller costs a timeout, never a hang.
#ifndef AROA_ROBOCLAW_H
#define AROA_ROBOCLAW_H
#include <stdint.h>
#include "config.h"
#include "hal.h"

enum : uint8_t {
  RC_SET_SERIAL_TIMEOUT = 14,  // RoboClaw user manual: [address, 14, value (100 ms units), CRC]
  RC_READ_ENC_M1 = 16, RC_READ_ENC_M2 = 17,
  RC_READ_MAIN_BATTERY = 24,   // reply: voltage (2, tenths of a volt), CRC (2)
  RC_SET_VELOCITY_PID_M1 = 28, RC_SET_VELOCITY_PID_M2 = 29,
  RC_SPEED_M1M2 = 37,
};

#define RC_MAX_PACKET 20

// Each returns the packet length written to out (CRC high byte first).
uint8_t rc_speed_m1m2(uint8_t address, int32_t m1, int32_t m2, uint8_t* out);
uint8_t rc_serial_timeout(uint8_t address, uint8_t tenths_s, uint8_t* out);          // 14
uint8_t rc_velocity_pid(uint8_t address, uint8_t command, uint32_t d, uint32_t p, uint32_t i,
                        uint32_t qpps, uint8_t* out);
// A ReadEncM1/M2 reply: value (4), status (1), CRC (2) over address, command and data.
bool rc_parse_encoder(uint8_t address, uint8_t command, const uint8_t* reply, uint32_t& value);
// A ReadMainBatteryVoltage reply: tenths of a volt (2), CRC (2) over address, command and data.
bool rc_parse_battery(uint8_t address, const uint8_t* reply, uint16_t& decivolts);

class RoboClawLink {
 public:
  enum Status : uint8_t { IDLE, BUSY, DONE, FAILED };
  explicit RoboClawLink(Hardware& hw) : hw_(hw), state_(IDLE), misses_(0), got_(0), want_(0) {}
  // A write packet; done when the 0xFF acknowledgement arrives.
  void start_write(const uint8_t* packet, uint8_t n);
  // ReadEncM1/M2 or ReadMainBatteryVoltage; the value is in `value()` once done.
  void start_read(uint8_t command);
  // BUSY while waiting; DONE or FAILED exactly once when the transaction ends, then IDLE.
  Status poll();
  uint32_t value() const { return value_; }
  uint8_t command() const { return command_; }
  bool faulty() const { return misses_ >= ROBOCLAW_MISSES_FOR_FAULT; }

 private:
  Status finish(bool ok);
  Hardware& hw_;
  Status state_;
  uint8_t misses_, got_, want_, command_;
  uint32_t started_, value_;
  uint8_t reply_[7];
};

#endif
