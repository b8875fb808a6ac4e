// The rover side of the link's frames: COBS with a 0x00 delimiter and CRC-16 (PROTOCOL.md).
#ifndef AROA_LINK_CODEC_H
#define AROA_LINK_CODEC_H
#include <stdint.h>

#define LINK_MIN_PAYLOAD 5
#define LINK_MAX_PAYLOAD 60
#define LINK_MAX_WIRE (LINK_MAX_PAYLOAD + 2)

enum : uint8_t {
  MSG_HELLO = 0x01, MSG_COMMAND = 0x02, MSG_HEARTBEAT = 0x03,
  MSG_HELLO_ACK = 0x81, MSG_ACK = 0x82, MSG_TELEMETRY = 0x83,
};

// COBS-encode n bytes (n < 254) into out (n + 1 bytes); returns the length written.
uint8_t cobs_encode(const uint8_t* in, uint8_t n, uint8_t* out);
// Decode n bytes in place (the output never overtakes the input); -1 if malformed.
int16_t cobs_decode(uint8_t* buf, uint8_t n);

// Wire bytes of one frame (delimiter included) into wire[LINK_MAX_WIRE]; returns the length.
uint8_t frame_build(uint8_t type, uint16_t seq, const uint8_t* body, uint8_t body_len, uint8_t* wire);

struct Frame {
  uint8_t type;
  uint16_t seq;
  const uint8_t* body;
  uint8_t body_len;
};

// Splits the byte stream at 0x00. Bytes before the first delimiter that do not decode are a
// partial frame (dropped, not counted).
class FrameReader {
 public:
  enum Result : int8_t { NOTHING = 0, FRAME = 1, REJECTED = -1 };
  FrameReader() : len_(0), synced_(false), overflow_(false) {}
  // Feed one byte; FRAME fills `out` (valid until the next feed), REJECTED counts a bad frame.
  Result feed(uint8_t byte, Frame& out);

 private:
  uint8_t buf_[LINK_MAX_WIRE];
  uint8_t len_;
  bool synced_;
  bool overflow_;
};

#endif
