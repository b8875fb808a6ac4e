// Runs the firmware's FrameReader over byte streams given as hex lines on stdin and prints, per
// line, the frames it accepts as "type seq body" (hex), ';'-separated. The Python tests feed the
// same streams to drivers/protocol.py and compare: both sides must accept exactly the same frames.
#include <stdio.h>
#include <string.h>
#include "link_codec.h"

static int nibble(int c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

int main() {
  static char line[1 << 16];
  while (fgets(line, sizeof line, stdin)) {
    FrameReader reader;
    Frame f;
    bool first = true;
    for (char* p = line; nibble(p[0]) >= 0 && nibble(p[1]) >= 0; p += 2) {
      uint8_t b = (uint8_t)(nibble(p[0]) << 4 | nibble(p[1]));
      if (reader.feed(b, f) != FrameReader::FRAME) continue;
      printf("%s%02x %u ", first ? "" : ";", f.type, f.seq);
      for (uint8_t i = 0; i < f.body_len; i++) printf("%02x", f.body[i]);
      first = false;
    }
    printf("\n");
    fflush(stdout);  // one answer per line: the caller waits for it
  }
  return 0;
}
