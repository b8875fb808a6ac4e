// The rover side of the link's frames: COBS with a 0x00 delimiter, CRC-32C seeded with each message
// type's schema byte (PROTOCOL.md).
#ifndef AROA_LINK_CODEC_H
#define AROA_LINK_CODEC_H
#include <stdint.h>

#define LINK_CRC_SIZE 4
#define LINK_MIN_PAYLOAD (3 + LINK_CRC_SIZE)
#define LINK_MAX_PAYLOAD 60
#define LINK_MAX_WIRE (LINK_MAX_PAYLOAD + 2)

enum : uint8_t {
  MSG_HELLO = 0x01, MSG_COMMAND = 0x02, MSG_HEARTBEAT = 0x03,
  MSG_HELLO_ACK = 0x81, MSG_ACK = 0x82, MSG_TELEMETRY = 0x83,
};

// Body lengths (PROTOCOL.md, "Messages").
#define HELLO_BODY 5
#define COMMAND_BODY 11
#define HEARTBEAT_BODY 4
#define HELLO_ACK_BODY 9
#define ACK_BODY 3
#define TELEMETRY_BODY 41

// A message type's schema byte (PROTOCOL.md: from its layout text) and body length; false for a
// type this protocol does not have.
bool link_schema(uint8_t type, uint8_t& schema, uint8_t& body_len);
// The frame CRC of a payload (type, seq, body): CRC-32C over the schema byte, then the payload.
uint32_t frame_crc(const uint8_t* payload, uint8_t n, uint8_t schema);

// COBS-encode n bytes (n < 254) into out (n + 1 bytes); returns the length written.
uint8_t cobs_encode(const uint8_t* in, uint8_t n, uint8_t* out);
// Decode n bytes in place (the output never overtakes the input); -1 if malformed.
int16_t cobs_decode(uint8_t* buf, uint8_t n);

// Wire bytes of one frame of a known type (delimiter included) into wire[LINK_MAX_WIRE]; returns
// the length.
uint8_t frame_build(uint8_t type, uint16_t seq, const uint8_t* body, uint8_t body_len, uint8_t* wire);

struct Frame {
  uint8_t type;
  uint16_t seq;
  const uint8_t* body;
  uint8_t body_len;
};

// Splits the byte stream at 0x00 and checks, in this order: the block's length, COBS, the payload
// length, a known type, the CRC with that type's schema byte, the type's body length. Bytes before
// the first delimiter that do not pass are a partial frame (dropped, not counted).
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
