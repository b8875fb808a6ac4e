#include "link_codec.h"
#include "bytes.h"
#include "crc16.h"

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
  uint8_t n = 3 + body_len;
  payload[0] = type;
  put_u16(payload + 1, seq);
  for (uint8_t i = 0; i < body_len; i++) payload[3 + i] = body[i];
  put_u16(payload + n, crc16(payload, n));
  uint8_t len = cobs_encode(payload, n + 2, wire);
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
  if (crc16(buf_, (uint8_t)(m - 2)) != get_u16(buf_ + m - 2)) return bad;
  out.type = buf_[0];
  out.seq = get_u16(buf_ + 1);
  out.body = buf_ + 3;
  out.body_len = (uint8_t)(m - 5);
  return FRAME;
}
