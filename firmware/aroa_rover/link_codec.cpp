#include "link_codec.h"
#include "bytes.h"
#include "crc32c.h"

// From PROTOCOL.md: the xor of the four bytes of CRC-32C(layout text). The cross-check test and
// the vectors hold them equal to drivers/protocol.py's.
static const uint8_t kSchema[][3] = {
    {MSG_HELLO, 0x61, HELLO_BODY},         {MSG_COMMAND, 0x42, COMMAND_BODY}, {MSG_HEARTBEAT, 0x9c, HEARTBEAT_BODY},
    {MSG_HELLO_ACK, 0x92, HELLO_ACK_BODY}, {MSG_ACK, 0xd9, ACK_BODY},         {MSG_TELEMETRY, 0xbb, TELEMETRY_BODY},
};

bool link_schema(uint8_t type, uint8_t& schema, uint8_t& body_len) {
  for (uint8_t i = 0; i < sizeof kSchema / sizeof kSchema[0]; i++) {
    if (kSchema[i][0] != type) continue;
    schema = kSchema[i][1];
    body_len = kSchema[i][2];
    return true;
  }
  return false;
}

uint32_t frame_crc(const uint8_t* payload, uint8_t n, uint8_t schema) {
  return crc32c_update(crc32c_update(0xFFFFFFFFUL, &schema, 1), payload, n) ^ 0xFFFFFFFFUL;
}

uint8_t cobs_encode(const uint8_t* in, uint8_t n, uint8_t* out) {
  uint8_t code_at = 0, code = 1, o = 1;
  for (uint8_t i = 0; i < n; i++) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      code++;  // n < 254: a block never fills
    }
  }
  out[code_at] = code;
  return o;
}

int16_t cobs_decode(uint8_t* buf, uint8_t n) {
  uint8_t i = 0, o = 0;
  while (i < n) {
    uint8_t code = buf[i];
    if (code == 0 || (uint16_t)i + code > n) return -1;
    for (uint8_t k = 1; k < code; k++) {
      uint8_t b = buf[i + k];
      if (b == 0) return -1;
      buf[o++] = b;
    }
    i += code;
    if (code != 0xFF && i < n) buf[o++] = 0;
  }
  return o;
}

uint8_t frame_build(uint8_t type, uint16_t seq, const uint8_t* body, uint8_t body_len, uint8_t* wire) {
  uint8_t payload[LINK_MAX_PAYLOAD];  // on the stack only while a frame is built
  uint8_t n = 3 + body_len, schema = 0, expected;
  link_schema(type, schema, expected);
  payload[0] = type;
  put_u16(payload + 1, seq);
  for (uint8_t i = 0; i < body_len; i++) payload[3 + i] = body[i];
  put_u32(payload + n, frame_crc(payload, n, schema));
  uint8_t len = cobs_encode(payload, n + LINK_CRC_SIZE, wire);
  wire[len++] = 0;
  return len;
}

FrameReader::Result FrameReader::feed(uint8_t byte, Frame& out) {
  if (byte != 0) {
    if (len_ < LINK_MAX_WIRE) buf_[len_++] = byte;
    else overflow_ = true;
    return NOTHING;
  }
  uint8_t n = len_;
  bool was_synced = synced_, overflow = overflow_;
  len_ = 0;
  overflow_ = false;
  synced_ = true;
  if (n == 0) return NOTHING;  // idle delimiters
  // Before the first delimiter we may have joined mid-frame: a bad block there is not an error
  // of the sender. A good one is kept; its CRC vouches for it.
  Result bad = was_synced ? REJECTED : NOTHING;
  if (overflow || n > LINK_MAX_WIRE - 1) return bad;
  int16_t m = cobs_decode(buf_, n);
  if (m < LINK_MIN_PAYLOAD || m > LINK_MAX_PAYLOAD) return bad;
  uint8_t schema, body_len;
  if (!link_schema(buf_[0], schema, body_len)) return bad;
  uint8_t n_crc = (uint8_t)(m - LINK_CRC_SIZE);
  if (frame_crc(buf_, n_crc, schema) != get_u32(buf_ + n_crc)) return bad;
  if (body_len != n_crc - 3) return bad;
  out.type = buf_[0];
  out.seq = get_u16(buf_ + 1);
  out.body = buf_ + 3;
  out.body_len = body_len;
  return FRAME;
}
