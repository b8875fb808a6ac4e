#include "roboclaw.h"
#include "bytes.h"
#include "config.h"
#include "crc16.h"

static uint8_t with_crc(uint8_t* out, uint8_t n) {
  uint16_t crc = crc16(out, n);
  out[n] = crc >> 8;
  out[n + 1] = (uint8_t)crc;
  return n + 2;
}

uint8_t rc_speed_m1m2(uint8_t address, int32_t m1, int32_t m2, uint8_t* out) {
  out[0] = address;
  out[1] = RC_SPEED_M1M2;
  put_be32(out + 2, (uint32_t)m1);
  put_be32(out + 6, (uint32_t)m2);
  return with_crc(out, 10);
}

uint8_t rc_serial_timeout(uint8_t address, uint8_t tenths_s, uint8_t* out) {
  out[0] = address;
  out[1] = RC_SET_SERIAL_TIMEOUT;
  out[2] = tenths_s;
  return with_crc(out, 3);
}

uint8_t rc_velocity_pid(uint8_t address, uint8_t command, uint32_t d, uint32_t p, uint32_t i,
                        uint32_t qpps, uint8_t* out) {
  out[0] = address;
  out[1] = command;
  put_be32(out + 2, d);
  put_be32(out + 6, p);
  put_be32(out + 10, i);
  put_be32(out + 14, qpps);
  return with_crc(out, 18);
}

// The CRC of a reply of n data bytes (then the CRC, high byte first), over address, command, data.
static bool reply_ok(uint8_t address, uint8_t command, const uint8_t* reply, uint8_t n) {
  uint16_t crc = crc16(reply, n, crc16_update(crc16_update(0, address), command));
  return crc == (((uint16_t)reply[n] << 8) | reply[n + 1]);
}

bool rc_parse_encoder(uint8_t address, uint8_t command, const uint8_t* reply, uint32_t& value) {
  if (!reply_ok(address, command, reply, 5)) return false;
  value = get_be32(reply);
  return true;
}

bool rc_parse_battery(uint8_t address, const uint8_t* reply, uint16_t& decivolts) {
  if (!reply_ok(address, RC_READ_MAIN_BATTERY, reply, 2)) return false;
  decivolts = (uint16_t)(reply[0] << 8 | reply[1]);
  return true;
}

void RoboClawLink::start_write(const uint8_t* packet, uint8_t n) {
  while (hw_.claw_read() >= 0) {}  // a late reply of an earlier transaction is not ours
  command_ = packet[1];
  want_ = 1;
  got_ = 0;
  hw_.claw_write(packet, n);
  started_ = hw_.now_ms();
  state_ = BUSY;
}

void RoboClawLink::start_read(uint8_t command) {
  while (hw_.claw_read() >= 0) {}
  uint8_t req[2] = {ROBOCLAW_ADDRESS, command};
  command_ = command;
  want_ = command == RC_READ_MAIN_BATTERY ? 4 : 7;
  got_ = 0;
  hw_.claw_write(req, 2);
  started_ = hw_.now_ms();
  state_ = BUSY;
}

RoboClawLink::Status RoboClawLink::finish(bool ok) {
  state_ = IDLE;
  if (ok) misses_ = 0;
  else if (misses_ < 255) misses_++;
  return ok ? DONE : FAILED;
}

RoboClawLink::Status RoboClawLink::poll() {
  if (state_ != BUSY) return IDLE;
  int16_t b;
  while (got_ < want_ && (b = hw_.claw_read()) >= 0) reply_[got_++] = (uint8_t)b;
  if (got_ == want_) {
    if (want_ == 1) return finish(reply_[0] == 0xFF);
    if (want_ == 4) {
      uint16_t dv = 0;
      bool ok = rc_parse_battery(ROBOCLAW_ADDRESS, reply_, dv);
      value_ = dv;
      return finish(ok);
    }
    return finish(rc_parse_encoder(ROBOCLAW_ADDRESS, command_, reply_, value_));
  }
  if ((uint32_t)(hw_.now_ms() - started_) > ROBOCLAW_REPLY_TIMEOUT_MS) return finish(false);
  return BUSY;
}
